"""Adaptive cooperative control of one slave arm (thesis chapter 3, Tables 3.1 and 3.2).

One :class:`CooperativeArmController` per arm; the arms are coupled only through the
object (decentralised scheme).  ROS-free numpy; Pinocchio only in torque mode.

Conventions (fixed here because the thesis text is not consistent about them)
-----------------------------------------------------------------------------
* ``f_i`` is the force the end-effector exerts ON THE OBJECT, f_i = ∇P(δ_i) (3.4); the
  arm feels -f_i: M q̈ + C q̇ + g = τ - Jᵀ f  (3.32).
* ε = p - p̂ = p - Z b̂ - p_known  (3.14), so ε = Z (b - b̂).
* The adaptation signs below are the ones for which the storage functions (3.27) and
  (3.44) really are non-increasing (3.30), (3.46).  Derivation with b̃ = b - b̂:
  ṗ = J Ĵ†(v + w1) = v + w1 + W(q, q̇) b̃ (A.1), so V̇_k contains f̃ᵀ W b̃, and
  ½ d/dt |ε|² descent needs b̂̇ ∝ +Zᵀ ε; hence (3.15) is implemented as
      b̂̇ = Γ_k ( Wᵀ(q, q̇) f̃ + Zᵀ ε ).
  For (3.32) with "- Jᵀ f" the torque has to *add* the estimated contact torque,
      τ = Y â - K_d σ + F(q, f) b̂ + w2          ((3.40) with the sign of (3.35)),
  giving M σ̇ + (C + K_d) σ = Y (â - a) + F (b̂ - b) + w2 and, with
      â̇ = -Γ_d Yᵀ σ                              (3.43)
      b̂̇ = Γ_k ( Zᵀ ε - Fᵀ σ )                    ((3.42), same sign fix),
  V̇_d = -σᵀ K_d σ - |ε|² + σᵀ w2  (3.46).  The "combined" law after (3.51) is
      b̂̇ = Γ_k ( Zᵀ ε - Fᵀ σ + Wᵀ(q, q̇) f̃ ).
  (The printed thesis signs, -Γ_k(Zᵀε + ...), would make b̂ climb the prediction error.)

Kinematic mode (``mode='velocity'``, Table 3.1):
    v  = ṗ_o^d - K_v f̃_f                            (3.19)
    u  = Ĵ†(q; b̂) (v + w1)                          (3.16), Ĵ† = Ĵᵀ (Ĵ Ĵᵀ + μ² I)⁻¹ (μ = damping, 0 = exact)
    f̃_f' = -λ_k f̃_f + λ_k f̃                        (3.20)
    b̂' as above with W(q, u) (the thesis's q̇ = u)
  output: qdot_ref = u and q_ref = ∫ u dt (for position-controlled arms such as the Motoman HSC).

Dynamic mode (``mode='torque'``, Table 3.2 + cascade 3.47–3.49):
    q̇_r = Ĵ†(v + w1)                                (3.47)
    q̈_r = d/dt[Ĵ†] (v + w1) + Ĵ† v̇,  v̇ = p̈_o^d - K_v λ_k (f̃ - f̃_f)
      d/dt Ĵ = Ḋ(q, q̇) b̂ + D(q) b̂̇, computed analytically: no force derivative (jerk) needed
    σ = q̇ - q̇_r                                     (3.38)
    τ = Y(q, q̇, q̇_r, q̈_r) â - K_d σ + F(q, f) b̂ + w2   (3.40)
  q_d (3.49) is integrated only as a diagnostic: q̇_d = q̇_r + λ_d q̃, q̃ = q - q_d
  (σ = q̃̇ + λ_d q̃ then holds, (3.38)); λ_d does not enter τ.

Discretisation (sample time dt, inputs held between samples): the force filter (3.20)
is discretised exactly for a piecewise-constant f̃ (zero-order hold):
f̃_f[k+1] = e^{-λ_k dt} f̃_f[k] + (1 - e^{-λ_k dt}) f̃[k]; the adaptation laws, q_ref and q_d
use forward Euler.  Every output of a step uses the state *before* that step's update
(so V_k, V_d evaluated from an output all refer to the same instant).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from coop_teleop_description.checks import real
from coop_teleop_description.scenario_model import DEFAULT_GRAVITY

from . import kernels as _k
from .kinematics import ArmKinematics, _vector, parse_task_axes

__all__ = ['CooperativeGains', 'CooperativeArmController', 'ControllerOutput', 'ControllerModel',
           'ControllerState', 'CooperativeLaw', 'TorqueLaw', 'PositionLaw', 'kinematic_adaptation',
           'desired_contact_forces', 'ContactForces', 'damped_pseudo_inverse', 'force_filter_step',
           'KINEMATIC_LAWS', 'MODES']

MODES = ('torque', 'velocity')
KINEMATIC_LAWS = ('composite', 'combined', 'gradient', 'none')


# ---------------------------------------------------------------------------- small helpers
def gain_matrix(name: str, value, size: int) -> np.ndarray:
    """Scalar -> value·I, vector -> diag, matrix -> as is; must be symmetric positive definite."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = float(a) * np.eye(size)
    elif a.shape == (size,):
        a = np.diag(a)
    elif a.shape != (size, size):
        raise ValueError(f'gain {name}: expected a scalar, {size} numbers or a {size}x{size} matrix, got shape {a.shape}')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'gain {name} must be finite')
    if not np.allclose(a, a.T, atol=1e-12 * max(1.0, np.abs(a).max())):
        raise ValueError(f'gain {name} must be symmetric')
    a = 0.5 * (a + a.T)
    if size and np.linalg.eigvalsh(a).min() <= 0:
        raise ValueError(f'gain {name} must be positive definite')
    return a


def _finite_vector(name: str, x, sizes) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1 or a.shape[0] not in sizes:
        raise ValueError(f'{name} must be a vector of length {" or ".join(map(str, sizes))}, got shape {a.shape}')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'{name} is not finite: {a}')
    return a


def _check_inverse(status: int, rel_det: float) -> None:
    """The ValueError of a singular Ĵ Ĵᵀ, from the status of kernels.inverse_spd_small."""
    if status == _k.SINGULAR_SCALE:
        raise ValueError('Ĵ Ĵᵀ is zero or not finite (arm at a singular configuration); use a damping > 0')
    if status == _k.SINGULAR_DET:
        raise ValueError(f'Ĵ Ĵᵀ is (near-)singular (relative det {rel_det:.3g}); use a damping > 0')


def _inverse_spd_small(A: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric m x m matrix, m <= 3, in closed form (adjugate / determinant,
    kernels.inverse_spd_small), with a relative-determinant singularity test; larger m uses numpy."""
    m = A.shape[0]
    if 1 <= m <= 3:
        inv, status, rel = _k.inverse_spd_small(_vector(A))
        _check_inverse(status, rel)
        return inv
    scale = float(np.trace(A)) / m if m else 1.0
    if not (scale > 0.0) or not math.isfinite(scale):
        raise ValueError('Ĵ Ĵᵀ is zero or not finite (arm at a singular configuration); use a damping > 0')
    c = np.linalg.cond(A)
    if not math.isfinite(c) or c > 1e12:
        raise ValueError(f'Ĵ Ĵᵀ is near-singular (cond {c:.3g}); use a damping > 0')
    return np.linalg.inv(A)


def damped_pseudo_inverse_apply(J: np.ndarray, rhs: np.ndarray, damping: float = 0.0):
    """y = (J Jᵀ + μ² I)⁻¹ rhs, with a clear ValueError at (near-)singular configurations
    (relative determinant below 1e-12) when μ = 0."""
    A = J @ J.T
    if damping > 0:
        A = A + (damping ** 2) * np.eye(A.shape[0])
    return _inverse_spd_small(A) @ rhs


def damped_pseudo_inverse(J: np.ndarray, damping: float = 0.0) -> np.ndarray:
    """Ĵ† = Ĵᵀ (Ĵ Ĵᵀ + μ² I)⁻¹  ((3.16); μ = damping, 0 gives the exact right pseudo-inverse)."""
    J = np.asarray(J, float)
    return J.T @ damped_pseudo_inverse_apply(J, np.eye(J.shape[0]), damping)


def force_filter_step(f_tilde_f: np.ndarray, f_tilde: np.ndarray, lambda_k: float, dt: float) -> np.ndarray:
    """Exact zero-order-hold step of (3.20), ḟ̃_f = -λ_k f̃_f + λ_k f̃:
    f̃_f[k+1] = e^{-λ_k dt} f̃_f[k] + (1 - e^{-λ_k dt}) f̃[k]."""
    e = math.exp(-lambda_k * dt)
    return e * np.asarray(f_tilde_f, float) + (1.0 - e) * np.asarray(f_tilde, float)


def desired_contact_forces(normals, grasp_force, object_mass: float = 0.0, pddot_o_d=None,
                           gravity=(0.0, 0.0, 0.0), shares=None) -> np.ndarray:
    """Desired contact forces f_i^d satisfying the dynamic constraint (3.21).

    f_i^d = f_g,i d_i - (1/n) Σ_j f_g,j d_j  +  s_i m_o (p̈_o^d - g)

    * ``normals`` (n, 3): d_i, from end-effector i into the object (normalised here);
    * ``grasp_force``: f_g [N], scalar or (n,), the squeeze along each normal; the mean is
      removed so the internal forces are self-equilibrated (Σ = 0; for opposed or
      symmetric normals the mean is already zero and f_i = f_g d_i exactly);
    * ``s_i`` (``shares``, default 1/n, normalised to sum 1): each arm's share of the
      force m_o (p̈_o^d - g) that accelerates the object and carries its weight
      (with gravity g in (3.7): m_o p̈_o = Σ f_i + m_o g).

    Hence Σ_i f_i^d = m_o (p̈_o^d - g), i.e. (3.21) (= m_o p̈_o^d without gravity).
    Returns (n, 3).
    """
    return ContactForces(normals, object_mass, gravity, shares)(grasp_force, pddot_o_d)


class ContactForces:
    """:func:`desired_contact_forces` (3.21) for fixed normals, object mass, gravity and shares:
    what does not change from tick to tick (the unit normals d_i, the shares s_i and, without an
    acceleration, s_i m_o (-g)) is checked and computed once; a call gives the (n, 3) forces."""

    def __init__(self, normals, object_mass: float = 0.0, gravity=(0.0, 0.0, 0.0), shares=None) -> None:
        d = np.asarray(normals, dtype=float)
        if d.ndim != 2 or d.shape[1] != 3 or d.shape[0] < 1:
            raise ValueError(f'normals must have shape (n, 3), got {d.shape}')
        nrm = np.linalg.norm(d, axis=1)
        if np.any(nrm < 1e-12) or not np.all(np.isfinite(nrm)):
            raise ValueError('normals must be finite non-zero vectors')
        self.unit_normals = d / nrm[:, None]
        n = d.shape[0]
        self.gravity = _finite_vector('gravity', gravity, (3,))
        self.object_mass = real('object_mass', object_mass, 0.0)
        if shares is None:
            self.shares = np.full(n, 1.0 / n)
        else:
            sh = np.asarray(shares, dtype=float)
            if sh.shape != (n,) or not np.all(np.isfinite(sh)) or abs(sh.sum()) < 1e-12:
                raise ValueError(f'shares must be {n} finite numbers with a non-zero sum')
            self.shares = sh / sh.sum()
        self._still = self._carried(np.zeros(3))        # the weight's share, p̈_o^d = 0

    def _carried(self, acc: np.ndarray) -> np.ndarray:
        return self.shares[:, None] * (self.object_mass * (acc - self.gravity))[None, :]

    def __call__(self, grasp_force, pddot_o_d=None) -> np.ndarray:
        d = self.unit_normals
        if isinstance(grasp_force, float):
            if not math.isfinite(grasp_force):
                raise ValueError('grasp_force must be finite')
            g = np.full(d.shape[0], grasp_force)
        else:
            g = np.array(np.broadcast_to(np.asarray(grasp_force, dtype=float), (d.shape[0],)))
            if not np.isfinite(g).all():
                raise ValueError('grasp_force must be finite')
        carried = self._still if pddot_o_d is None else self._carried(_finite_vector('pddot_o_d', pddot_o_d, (3,)))
        return _k.contact_forces(d, g, carried)


# ---------------------------------------------------------------------------- gains / output
@dataclass
class CooperativeGains:
    """Controller gains (thesis symbols; defaults = Table 4.2 where it gives one).

    K_v      kinematic control gain of (3.19) (scalar or m x m)             Table 4.2: 0.01
    lambda_k force-filter cut-off λ_k [rad/s] of (3.20)                      Table 4.2: 1
    Gamma_k  kinematic adaptation gain Γ_k (scalar or ℓ x ℓ)                 Table 4.2 Λ_k: 100
    Gamma_eps weight γ_ε > 0 of the prediction error in (3.15)/(3.42):
             b̂̇ = Γ_k (γ_ε Zᵀ ε - Fᵀσ ...); 1 = the thesis's law. The storage functions
             (3.27)/(3.44) are unchanged and their derivative gets -γ_ε |ε|² instead of
             -|ε|², so any γ_ε > 0 keeps (3.30)/(3.46). With a noisy force sensor a small
             Γ_k and a large γ_ε keep the prediction loop (noise-free: ε depends on q and b̂
             only) fast while the noisy Fᵀσ / Wᵀf̃ terms move b̂ little.
    K_d      dynamic gain K_d of (3.40) (scalar or n x n)                    Table 4.2: 20
    lambda_d λ_d of (3.38), only for the q_d diagnostic in the cascade
    Gamma_d  dynamic adaptation gain Γ_d (scalar or 10n x 10n)               Table 4.2 Λ_d: 100
    damping  μ of the damped pseudo-inverse (0 = exact Ĵ†)
    kinematic_law  'composite' ((3.15) in velocity mode, (3.42) in torque mode),
                   'combined' (the law after (3.51): Zᵀε - Fᵀσ + Wᵀf̃), 'gradient' ((3.13),
                   force term only, no prediction error), 'none' (b̂ frozen)
    adapt_dynamics  False freezes â
    """

    K_v: object = 0.01
    lambda_k: float = 1.0
    Gamma_k: object = 100.0
    Gamma_eps: float = 1.0
    K_d: object = 20.0
    lambda_d: float = 1.0
    Gamma_d: object = 100.0
    damping: float = 0.0
    kinematic_law: str = 'composite'
    adapt_dynamics: bool = True

    @classmethod
    def from_dict(cls, d: dict | None) -> 'CooperativeGains':
        d = dict(d or {})
        allowed = set(cls.__dataclass_fields__)
        unknown = set(d) - allowed
        if unknown:
            raise ValueError(f'unknown controller gain(s) {sorted(unknown)}; allowed: {sorted(allowed)}')
        return cls(**d)

    @classmethod
    def from_section(cls, gains) -> 'CooperativeGains':
        """From the scenario's typed ``controller.gains`` (scenario_model.Gains)."""
        return cls(**dict(gains))


@dataclass
class ControllerOutput:
    """Result of one controller step (all in task coordinates where m-dimensional).

    tau        joint torques (torque mode) else None
    qdot_ref   u of (3.16) in velocity mode, q̇_r of (3.47) in torque mode
    q_ref      integrated u (velocity mode, value for the end of this step) else None
    qddot_r    q̈_r (torque mode) else None
    sigma      σ = q̇ - q̇_r (3.38) (torque mode) else None
    q_tilde    q - q_d (torque mode diagnostic) else None
    eps        prediction error ε = p - Z b̂ - p_known (3.14)
    p_hat      Z b̂ + p_known (3.11)
    f_tilde    f̃ = f - f^d;  f_tilde_f: filtered f̃_f (3.20) used in this step;  v: (3.19)
    b_hat, a_hat              estimates used in this step (a_hat None in velocity mode)
    b_hat_dot, a_hat_dot      their time derivatives from the adaptation laws
    filter_storage            ½ f̃_fᵀ (K_v/λ_k) f̃_f, the λ_l term of (3.27) (λ_l = K_v/λ_k)
    """

    t: float
    tau: np.ndarray | None
    qdot_ref: np.ndarray
    q_ref: np.ndarray | None
    qddot_r: np.ndarray | None
    sigma: np.ndarray | None
    q_tilde: np.ndarray | None
    eps: np.ndarray
    p_hat: np.ndarray
    f_tilde: np.ndarray
    f_tilde_f: np.ndarray
    v: np.ndarray
    b_hat: np.ndarray
    a_hat: np.ndarray | None
    b_hat_dot: np.ndarray
    a_hat_dot: np.ndarray | None
    filter_storage: float

    def as_dict(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(self).items()}


# ---------------------------------------------------------------------------- model / state
class ControllerModel:
    """What one arm's controller knows, the same in both modes (beside :class:`ControllerState`,
    as Pinocchio's ``Model`` beside its ``Data``): the nominal arm and its kinematics, the gains
    K_v, λ_k, Γ_k, γ_ε, μ and the constants derived from them, b̂(0).

    nominal_arm : ArmDescription of the *nominal* model; b̂(0) = its kinematic parameters unless
        ``b_hat0`` is given.  Only α, θ, the joint kinds, the base and the structure of b are exact.
    """

    RUNTIME_GAINS = ('K_v', 'lambda_k')

    def __init__(self, nominal_arm, gains=None, dt=1e-3, task_axes=None, b_hat0=None):
        self.arm = nominal_arm
        self.dt = real('dt', dt, 0.0, strict=True)
        self.gains = gains if isinstance(gains, CooperativeGains) else CooperativeGains.from_dict(gains)
        g = self.gains
        if g.kinematic_law not in KINEMATIC_LAWS:
            raise ValueError(f'kinematic_law must be one of {KINEMATIC_LAWS}, got {g.kinematic_law!r}')
        self.law_code = _k.LAW_CODES[g.kinematic_law]        # the law's number in the kernels
        self.task_axes = parse_task_axes(task_axes)
        self.sel = np.array(self.task_axes)
        self.kin = ArmKinematics(nominal_arm, self.task_axes)
        self.n, self.m, self.l = self.kin.n, self.kin.m, self.kin.l
        self.K_v = gain_matrix('K_v', g.K_v, self.m)
        self.lambda_k = real('lambda_k', g.lambda_k, 0.0, strict=True)
        self.Gamma_k = gain_matrix('Gamma_k', g.Gamma_k, self.l)
        self.gamma_eps = real('Gamma_eps', g.Gamma_eps, 0.0, strict=True)       # γ_ε
        self.damping = real('damping', g.damping, 0.0)
        self.Gk_inv = np.linalg.inv(self.Gamma_k) if self.l else np.zeros((0, 0))
        self.damp_eye = (self.damping ** 2) * np.eye(self.m)
        self._derive()
        b0 = self.kin.b_nominal if b_hat0 is None else b_hat0
        self.b0 = np.asarray(b0, float).copy()
        if self.b0.shape != (self.l,) or not np.all(np.isfinite(self.b0)):
            raise ValueError(f'b_hat0 must be {self.l} finite numbers, got {b0!r}')

    def _derive(self) -> None:
        """λ_l of (3.27) (K_v = λ_l λ_k) and the exact ZOH decay exp(−λ_k dt) of the filter (3.20)."""
        self.Lambda_l = self.K_v / self.lambda_k
        self.filter_decay = math.exp(-self.lambda_k * self.dt)

    def set_gain(self, name: str, value: float) -> None:
        """K_v (3.19) or λ_k (3.20) as a scalar (times the identity); the derived constants follow."""
        if name == 'K_v':
            self.K_v = value * np.eye(self.m)
        else:
            self.lambda_k = value
        self._derive()

    def task(self, name, x) -> np.ndarray:
        """World 3-vector or task m-vector -> task m-vector."""
        if x is None:
            raise ValueError(f'{name} is required')
        a = _vector(x)
        if a.shape == (self.m,):
            return a
        if a.shape == (3,):
            return a[self.sel]
        raise ValueError(f'{name} must be a vector of length 3' + (f' or {self.m}' if self.m != 3 else '')
                         + f', got shape {a.shape}')


@dataclass
class ControllerState:
    """What one arm's controller integrates (the ``Data`` beside :class:`ControllerModel`):
    the estimates b̂, â, the force filter f̃_f (3.20), q_ref = ∫u dt (position mode), q_d (3.49)."""

    b_hat: np.ndarray
    f_tilde_f: np.ndarray
    a_hat: np.ndarray | None = None
    q_ref: np.ndarray | None = None
    q_d: np.ndarray | None = None
    t: float = 0.0
    steps: int = 0


@dataclass(frozen=True)
class StepInputs:
    """One tick's inputs, checked: shapes, task coordinates, finiteness."""

    q: np.ndarray
    qdot: np.ndarray | None
    f_raw: np.ndarray          # measured contact force as given (world 3-vector or task vector)
    f_task: np.ndarray
    f_d: np.ndarray
    pdot_o_d: np.ndarray
    pddot_o_d: np.ndarray
    p: np.ndarray | None
    w1: np.ndarray
    w2: np.ndarray | None


@dataclass(frozen=True)
class _KinematicTerms:
    """The terms both laws share: Ĵ(q; b̂), f̃, f̃_f, v (3.19), v + w1, p̂ (3.11), ε (3.14)."""

    kt: object
    J_hat: np.ndarray
    f_tilde: np.ndarray
    f_tilde_f: np.ndarray
    v: np.ndarray
    vw: np.ndarray
    p_hat: np.ndarray
    eps: np.ndarray


def kinematic_adaptation(model: ControllerModel, terms: _KinematicTerms, force_term: np.ndarray) -> np.ndarray:
    """b̂̇ of the configured ``kinematic_law``, one selector for both laws (signs: module doc).

    ``force_term`` is the law's own gradient term: Wᵀ(q, u) f̃ in position mode ((3.13), (3.15)),
    −Fᵀ(q, f) σ in torque mode ((3.42)).
      'none'       b̂ frozen
      'gradient'   Γ_k · force_term                                  ((3.13), no prediction error)
      'composite'  Γ_k (γ_ε Zᵀ ε + force_term)                       ((3.15) / (3.42))
      'combined'   Γ_k (γ_ε Zᵀ ε + force_term + Wᵀ(q, q̇) f̃)          (after (3.51), torque mode)
    """
    law = model.law_code
    Wt_f = terms.kt.W().T @ terms.f_tilde if law == _k.LAW_CODES['combined'] else np.zeros(model.l)
    return _k.adaptation_rate(law, model.Gamma_k, model.gamma_eps, terms.kt.Z, terms.eps, _vector(force_term), Wt_f)


def _vec(name, x, size):
    """Shape check only (finiteness is checked once for all inputs in CooperativeLaw.inputs)."""
    if x is None:
        raise ValueError(f'{name} is required')
    a = _vector(x)
    if a.shape != (size,):
        raise ValueError(f'{name} must be a vector of length {size}, got shape {a.shape}')
    return a


# ---------------------------------------------------------------------------- the two laws
class CooperativeLaw:
    """What the two laws share: checking a tick's inputs, the kinematic terms, the adaptation
    selector, the force filter and committing the state.  Holds no state of its own."""

    mode = ''
    torque = False
    RUNTIME_GAINS: tuple[str, ...] = ()

    def __init__(self, model: ControllerModel) -> None:
        self.model = model

    def initial_state(self, q0=None, f_tilde_f0=None) -> ControllerState:
        """b̂(0); f̃_f = f_tilde_f0 (default 0); q_ref, q_d = q0 (default: the first measured q)."""
        md = self.model
        q_ref = None if q0 is None else _finite_vector('q0', q0, (md.n,)).copy()
        return ControllerState(
            b_hat=md.b0.copy(), a_hat=self._a_hat0(),
            f_tilde_f=(np.zeros(md.m) if f_tilde_f0 is None
                       else _finite_vector('f_tilde_f0', f_tilde_f0, (md.m,)).copy()),
            q_ref=q_ref, q_d=None if q0 is None else q_ref.copy())

    def _a_hat0(self):
        return None

    def inputs(self, q, qdot, p_meas, f_meas, pdot_o_d, f_d, pddot_o_d=None, w=None) -> StepInputs:
        """Checked inputs of one tick (see CooperativeArmController.step); ValueError otherwise."""
        md, torque = self.model, self.torque
        q = _vec('q', q, md.n)
        inputs = [('q', q)]
        if torque or qdot is not None:
            qdot = _vec('qdot', qdot, md.n)
            inputs.append(('qdot', qdot))
        f_raw = _vector(f_meas) if f_meas is not None else None
        f_task = md.task('f_meas', f_raw)
        fd = md.task('f_d', f_d)
        vd = md.task('pdot_o_d', pdot_o_d)
        inputs += [('f_meas', f_raw), ('f_d', fd), ('pdot_o_d', vd)]
        p = None
        if p_meas is not None or md.gains.kinematic_law != 'gradient' or torque:
            p = md.task('p_meas', p_meas)
            inputs.append(('p_meas', p))
        if pddot_o_d is None:
            ad = np.zeros(md.m)
        else:
            ad = md.task('pddot_o_d', pddot_o_d)
            inputs.append(('pddot_o_d', ad))
        if torque:
            w2 = np.zeros(md.n) if w is None else _vec('w2', w, md.n)
            w1 = np.zeros(md.m)
            inputs.append(('w2', w2))
        else:
            w1, w2 = np.zeros(md.m) if w is None else md.task('w1', w), None
            inputs.append(('w1', w1))
        if not np.isfinite(np.concatenate([a for _, a in inputs])).all():
            bad = [name for name, a in inputs if not np.isfinite(a).all()]
            raise ValueError(f'non-finite input(s) {bad}: step rejected, state unchanged')
        return StepInputs(q, qdot, f_raw, f_task, fd, vd, ad, p, w1, w2)

    def kinematic_terms(self, state: ControllerState, x: StepInputs) -> _KinematicTerms:
        """Ĵ, f̃, v (3.19), v + w1, p̂ (3.11), ε (3.14) of kernels.kinematic_law_terms."""
        md = self.model
        kin = md.kin
        kt = kin.terms(x.q, x.qdot if self.torque else None)
        has_p = x.p is not None
        J_hat, f_tilde, v, vw, p_hat, eps = _k.kinematic_law_terms(
            kt.z, kt.V, kt.Z, kt.p_known, kin.cmask, kt._qp, kin.prismatic_idx, kin.sel, state.b_hat,
            state.f_tilde_f, md.K_v, x.pdot_o_d, x.w1, x.f_task, x.f_d, x.p if has_p else x.f_d, has_p)
        return _KinematicTerms(kt, J_hat, f_tilde, state.f_tilde_f, v, vw, p_hat, eps)

    def finish(self, state: ControllerState, c: _KinematicTerms, b_dot, qdot_ref, checks, output: dict,
               update: dict) -> tuple[ControllerOutput, ControllerState]:
        """The filter (3.20) and b̂ update (kernels.law_commit), the finiteness check, the output and
        the next state (every output refers to the state before this step's update)."""
        md = self.model
        new_b, new_ff, storage = _k.law_commit(state.b_hat, b_dot, md.dt, c.f_tilde_f, c.f_tilde, md.filter_decay,
                                               md.Lambda_l)
        if not np.isfinite(np.concatenate([qdot_ref, c.eps, new_b, new_ff, b_dot] + checks)).all():
            _non_finite()
        return self.committed(state, (c.eps, c.p_hat, c.f_tilde, c.f_tilde_f, c.v), b_dot, qdot_ref,
                              (new_b, new_ff, storage), output, update)

    def committed(self, state: ControllerState, terms: tuple, b_dot, qdot_ref, commit: tuple, output: dict,
                  update: dict) -> tuple[ControllerOutput, ControllerState]:
        """The output and the next state from the checked values: ``terms`` = (ε, p̂, f̃, f̃_f, v),
        ``commit`` = (new b̂, new f̃_f, filter storage) of kernels.law_commit."""
        md = self.model
        eps, p_hat, f_tilde, f_tilde_f, v = terms
        new_b, new_ff, storage = commit
        out = ControllerOutput(
            t=state.t, qdot_ref=qdot_ref.copy(), eps=eps, p_hat=p_hat, f_tilde=f_tilde,
            f_tilde_f=f_tilde_f.copy(), v=v, b_hat=state.b_hat.copy(), b_hat_dot=b_dot,
            filter_storage=float(storage), **output)
        return out, replace(state, b_hat=new_b, f_tilde_f=new_ff, t=state.t + md.dt, steps=state.steps + 1,
                            **update)


def _non_finite():
    raise ValueError('controller step produced non-finite values (gains too high for dt, or a singularity); '
                     'state left unchanged')


class PositionLaw(CooperativeLaw):
    """Kinematic cooperative control of Table 3.1 (Theorem 2), for position-controlled arms:

        u    = Ĵ†(q; b̂) (v + w1)                      (3.16)
        b̂̇    = Γ_k ( Wᵀ(q, u) f̃ + γ_ε Zᵀ ε )            (3.15), the thesis's q̇ = u
        q_ref = ∫ u dt                                  (forward Euler)

    The output is the joint reference (q_ref, qdot_ref = u).
    """

    mode = 'velocity'

    def __init__(self, model: ControllerModel) -> None:
        if model.gains.kinematic_law == 'combined':
            raise ValueError("kinematic_law 'combined' (after (3.51)) needs mode='torque'")
        super().__init__(model)

    def step(self, state: ControllerState, x: StepInputs) -> tuple[ControllerOutput, ControllerState]:
        md = self.model
        c = self.kinematic_terms(state, x)
        y = _inverse_spd_small(c.J_hat @ c.J_hat.T + md.damp_eye) @ c.vw
        u = c.J_hat.T @ y                             # u = Ĵ†(v + w1)  (3.16)
        b_dot = kinematic_adaptation(md, c, c.kt.W(u).T @ c.f_tilde)   # W(q, q̇ = u)
        q_base = state.q_ref if state.q_ref is not None else x.q
        q_ref_next = q_base + md.dt * u
        output = dict(tau=None, q_ref=q_ref_next.copy(), qddot_r=None, sigma=None, q_tilde=None,
                      a_hat=None, a_hat_dot=None)
        return self.finish(state, c, b_dot, u, [q_ref_next], output, {'q_ref': q_ref_next})


class TorqueLaw(CooperativeLaw):
    """Dynamic cooperative control of Table 3.2 with the cascade (3.47)–(3.49), for
    torque-controlled arms (Theorem 4); the dynamic part of the model lives here:

        q̇_r = Ĵ†(v + w1)                                      (3.47)
        σ   = q̇ − q̇_r                                         (3.38)
        τ   = Y(q, q̇, q̇_r, q̈_r) â − K_d σ + F(q, f) b̂ + w2      (3.40), sign of (3.35)
        â̇   = −Γ_d Yᵀ σ                                        (3.43)
        b̂̇   = Γ_k ( γ_ε Zᵀ ε − Fᵀ σ )                           (3.42)

    gravity : world gravity of the dynamic regressor Y (3.39)
    regressor_arm : the arm whose geometry builds Y (default the nominal arm); Theorem 4 assumes
        Y is "measured from system signals", i.e. built on the true geometry
    a_hat0 : â(0), default the nominal arm's dynamic parameters
    """

    mode = 'torque'
    torque = True
    RUNTIME_GAINS = ('K_d',)

    def __init__(self, model: ControllerModel, gravity=DEFAULT_GRAVITY, regressor_arm=None, a_hat0=None) -> None:
        super().__init__(model)
        from .dynamics import ArmDynamics, dynamic_parameters
        g = model.gains
        self.dyn = ArmDynamics(regressor_arm if regressor_arm is not None else model.arm, gravity=gravity)
        if self.dyn.n != model.n:
            raise ValueError('regressor_arm must have as many joints as nominal_arm')
        self.K_d = gain_matrix('K_d', g.K_d, model.n)
        self.lambda_d = real('lambda_d', g.lambda_d, 0.0, strict=True)
        self.Gamma_d = gain_matrix('Gamma_d', g.Gamma_d, self.dyn.n_params)
        self.Gd_inv = np.linalg.inv(self.Gamma_d)
        a0 = dynamic_parameters(model.arm) if a_hat0 is None else a_hat0
        self.a0 = _finite_vector('a_hat0', a0, (self.dyn.n_params,)).copy()
        self._blocks()

    def _a_hat0(self):
        return self.a0.copy()

    def set_gain(self, name: str, value: float) -> None:
        """K_d of (3.40) as a scalar (times the identity)."""
        self.K_d = value * np.eye(self.model.n)

    def _blocks(self) -> None:
        """The slices of the work array of kernels.torque_cascade / torque_finish (kernels.torque_layout)."""
        md = self.model
        sizes = _k.torque_layout(md.n, md.m, md.l, self.dyn.n_params)
        ends = np.cumsum(sizes)
        self._work_size = int(ends[-1])
        self._slices = tuple(slice(int(e - s), int(e)) for s, e in zip(sizes, ends))

    def step(self, state: ControllerState, x: StepInputs) -> tuple[ControllerOutput, ControllerState]:
        """kernels.torque_cascade (q̇_r (3.47), σ (3.38), F (3.34), b̂̇ (3.42), q̈_r), Pinocchio's Y
        (3.39), then kernels.torque_finish (τ (3.40), â̇ (3.43), q_d (3.49), the state update)."""
        md = self.model
        kin = md.kin
        buf = np.empty(self._work_size)
        status, rel = _k.torque_cascade(
            buf, x.q, x.qdot, kin.theta, kin._rev_f, kin._Cc, kin._Cs, kin._C0, kin.R_base, kin.p_base,
            kin.col_frame, kin._col_axis, kin.prismatic_idx, kin.l, kin.sel, kin.cmask, state.b_hat,
            state.f_tilde_f, md.K_v, x.pdot_o_d, x.pddot_o_d, x.f_task, x.f_d, kin.world_force(x.f_raw), x.p,
            md.damp_eye, md.law_code, md.Gamma_k, md.gamma_eps, md.lambda_k, self.dyn.n_params)
        _check_inverse(status, rel)                   # (Ĵ Ĵᵀ + μ² I)⁻¹ exists
        (qdot_r, qddot_r, sigma, eps, p_hat, f_tilde, v, b_dot, tau, a_dot, q_tilde, q_d_next, new_a, new_b,
         new_ff, _) = [buf[s] for s in self._slices]
        Y = self.dyn.slotine_li_regressor(x.q, x.qdot, qdot_r, qddot_r)
        finite, storage = _k.torque_finish(
            buf, Y, state.a_hat, state.b_hat, x.w2, self.K_d, self.Gamma_d, md.gains.adapt_dynamics, x.q,
            state.q_d if state.q_d is not None else x.q, self.lambda_d, md.dt, state.f_tilde_f, md.Lambda_l,
            md.filter_decay)
        if not finite:
            _non_finite()
        output = dict(tau=tau, q_ref=None, qddot_r=qddot_r, sigma=sigma, q_tilde=q_tilde,
                      a_hat=state.a_hat.copy(), a_hat_dot=a_dot)
        return self.committed(state, (eps, p_hat, f_tilde, state.f_tilde_f, v), b_dot, qdot_r,
                              (new_b, new_ff, storage), output, {'a_hat': new_a, 'q_d': q_d_next})


# ---------------------------------------------------------------------------- controller
class CooperativeArmController:
    """Adaptive cooperative controller of one arm (Tables 3.1 / 3.2 + cascade): a
    :class:`ControllerModel`, the law of its mode (:class:`TorqueLaw` or :class:`PositionLaw`)
    and the :class:`ControllerState` it integrates.

    Parameters
    ----------
    nominal_arm : ArmDescription of the *nominal* model (see ControllerModel)
    gains : CooperativeGains or dict
    mode : 'torque' (Table 3.2 + cascade, TorqueLaw) or 'velocity' (Table 3.1, PositionLaw)
    dt : sample time [s]
    task_axes : e.g. [0, 1] for planar arms in the horizontal plane; default x, y, z
    gravity, regressor_arm, a_hat0 : of the dynamic regressor (torque mode, see TorqueLaw)
    b_hat0 : initial kinematic estimate overriding the nominal arm's
    """

    def __init__(self, nominal_arm, gains=None, mode='torque', dt=1e-3, task_axes=None,
                 gravity=DEFAULT_GRAVITY, regressor_arm=None, b_hat0=None, a_hat0=None):
        if mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {mode!r}')
        self.model = ControllerModel(nominal_arm, gains, dt, task_axes, b_hat0)
        self.law = (TorqueLaw(self.model, gravity, regressor_arm, a_hat0) if mode == 'torque'
                    else PositionLaw(self.model))
        self.reset()

    # ------------------------------------------------------------------ model and state, read-only views
    mode = property(lambda self: self.law.mode)
    arm = property(lambda self: self.model.arm)
    dt = property(lambda self: self.model.dt)
    gains = property(lambda self: self.model.gains)
    task_axes = property(lambda self: self.model.task_axes)
    kin = property(lambda self: self.model.kin)
    n = property(lambda self: self.model.n)
    m = property(lambda self: self.model.m)
    l = property(lambda self: self.model.l)  # noqa: E741 (the thesis's ℓ)
    K_v = property(lambda self: self.model.K_v)
    lambda_k = property(lambda self: self.model.lambda_k)
    Lambda_l = property(lambda self: self.model.Lambda_l)
    dyn = property(lambda self: self.law.dyn if self.law.torque else None)
    K_d = property(lambda self: self.law.K_d if self.law.torque else None)
    b_hat = property(lambda self: self.state.b_hat)
    a_hat = property(lambda self: self.state.a_hat)
    f_tilde_f = property(lambda self: self.state.f_tilde_f)
    q_ref = property(lambda self: self.state.q_ref)
    q_d = property(lambda self: self.state.q_d)
    t = property(lambda self: self.state.t)
    steps = property(lambda self: self.state.steps)

    # ------------------------------------------------------------------ run-time gains
    @property
    def runtime_gains(self) -> tuple[str, ...]:
        """The gains that can change while running: K_v, λ_k, and K_d in torque mode."""
        return ControllerModel.RUNTIME_GAINS + self.law.RUNTIME_GAINS

    def check_gain(self, name: str, value) -> float:
        """The value ``set_gain`` would take (a finite number > 0); ValueError says why not."""
        if name not in self.runtime_gains:
            raise ValueError(f'{name!r} is not a run-time gain of this controller')
        return real(name, value, 0.0, strict=True)

    def set_gain(self, name: str, value: float) -> None:
        """Change one gain while running (a scalar times the identity): ``K_v`` (3.19),
        ``lambda_k`` (3.20), ``K_d`` (3.40, torque mode). The constants derived from it follow:
        λ_l of (3.27) (K_v = λ_l λ_k) and the filter's exact ZOH decay exp(−λ_k dt)."""
        value = self.check_gain(name, value)
        (self.law if name in self.law.RUNTIME_GAINS else self.model).set_gain(name, value)

    # ------------------------------------------------------------------ state
    def reset(self, q0=None, f_tilde_f0=None) -> None:
        """Back to the initial estimates; f̃_f = f_tilde_f0 (default 0); q_ref, q_d = q0 (default: first measured q)."""
        self.state = self.law.initial_state(q0, f_tilde_f0)

    def parameter_storage(self, b_true=None, a_true=None) -> dict:
        """½ b̃ᵀ Γ_k⁻¹ b̃ and ½ ãᵀ Γ_d⁻¹ ã of (3.27) / (3.44) for the *current* estimates
        (call before step() to pair them with that step's output)."""
        out = {}
        if b_true is not None:
            bt = np.asarray(b_true, float) - self.state.b_hat
            out['kinematic'] = 0.5 * float(bt @ self.model.Gk_inv @ bt)
        if a_true is not None and self.state.a_hat is not None:
            at = np.asarray(a_true, float) - self.state.a_hat
            out['dynamic'] = 0.5 * float(at @ self.law.Gd_inv @ at)
        return out

    # ------------------------------------------------------------------ one tick
    def step(self, q, qdot, p_meas, f_meas, pdot_o_d, f_d, pddot_o_d=None, w=None) -> ControllerOutput:
        """One control tick.

        q, qdot   measured joint positions / velocities (qdot may be None in velocity mode)
        p_meas    measured end-effector position (world 3-vector or task m-vector)
        f_meas    measured contact force on the object (world 3-vector, or task m-vector)
        pdot_o_d  desired object velocity ṗ_o^d;  pddot_o_d its derivative (default 0)
        f_d       desired contact force f^d of this arm (see desired_contact_forces)
        w         the external input: w1 (task vector) in velocity mode, w2 (n) in torque mode
        Raises ValueError on non-finite or mis-sized inputs or a singular Ĵ Ĵᵀ; the
        controller state is then left unchanged.
        """
        x = self.law.inputs(q, qdot, p_meas, f_meas, pdot_o_d, f_d, pddot_o_d, w)
        out, self.state = self.law.step(self.state, x)
        return out
