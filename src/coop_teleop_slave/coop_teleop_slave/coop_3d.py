"""The 3-D cooperative experiment of thesis 4.2.1 as a kinematic simulation: (4.22)-(4.29) on the DIA10.

Robot.  The 15-joint DIA10 tree (Table D.1, q_M of (D.3a)); J_M (D.3b) is the 12 x 15 stack of the two hands'
geometric Jacobians (D.2) over q_M, the torso q1 in both.  Hand 1 is the left arm (shoulder at y = −0.38 m),
hand 2 the right arm (y = +0.38 m), so that p_r = p_2 − p_1 points from hand 1 along its approach axis z_1 to
hand 2, p_r = L_c R_1 z (4.22b).

Orientations (Fig. 4.14).  At φ = 0 hand 1 has R_1° = [z x y] (its x axis up, y forward, approach z along +y)
and hand 2 R_2° = R_1° R(x, π) = [z −x −y]: the hands face each other.  Their relative rotation is π, where
the absolute orientation (1.14) is ambiguous, so, as the thesis does, each hand's orientation is multiplied
by a constant rotation, C_1 = R(x, π/2), C_2 = R(x, −π/2): R_1 C_1 = R_2 C_2 = R_a, R_r = I.  The control
error is unchanged by it: (Q_i C_i) ∗ (Q_i^d C_i)⁻¹ = Q_i ∗ (Q_i^d)⁻¹.

Reference (4.22)-(4.27) of case n (:data:`CASES`): at τ = t + 4 s (the thesis's start at an extreme of the
line, where every desired velocity is zero),

    p_a^d = p_a° + d sin(ωτ) m,   φ^d = (π/8) sin(ωτ),   R_a^d = R(r, φ^d) R_a°,   R_r^d = I,
    p_r^d = R(r, φ^d) p_r°,  p_r° = L_c y  (= L_c R_1^d z, (4.22b) read with the desired R_1),
    ṗ_a^d = d ω cos(ωτ) m,   ω_a^d = φ̇^d r,   ṗ_r^d = ω_a^d × p_r^d (4.24),   ω_r^d = 0,

ω = π/8 rad/s, d = 0.1 m, L_c = 0.3 m, p_a° = (0, 0, 1.8) m (reachable: both arms' manipulability is ~0.15
there).  The hands' references follow from (1.15a)-(1.16) and their velocity form.

Control (4.28)-(4.29): v_i = [ṗ_i^d − K_p p̃_i; ω_i^d − K_o Q̃_v,i], q̇ = J_M† [v_1; v_2] with the damped
pseudo-inverse of damping μ (J_M is 12 x 15, so the printed J_M⁻¹ is read as J_M†), K_p = K_o = 10.
Integration: explicit Euler, q_{k+1} = q_k + h q̇_k.  Kinematic, as the thesis's simulation of the robot's
position mode: no dynamics, no joint limits, no collision checking.

Initial joints: the exact solution of the hand poses at τ = 4 s (zero initial error) by Newton steps from
:data:`SEED` (how it was chosen: the comment above it).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from coop_teleop_description import load_tree, manipulability

from . import cooperative_kinematic as ck
from . import cooperative_space as cs
from . import quaternion as qu

__all__ = ['D', 'L_C', 'OMEGA', 'T_START', 'K_P', 'K_O', 'MU', 'P_A_O', 'HANDS', 'CASES', 'Case', 'Dia10Hands',
           'Reference', 'reference', 'hand_references', 'initial_joints', 'Run3D', 'run', 'metrics', 'pose_metrics',
           'angle']

D, L_C, OMEGA, T_START = 0.1, 0.3, math.pi / 8, 4.0       # (4.22): m, m, rad/s, s (start at an extreme)
K_P = K_O = 10.0                                           # 4.2.1
# damping μ of J_M† (m, rad): J_M's smallest singular value stays >= 0.13 along the three cases, so μ scales q̇
# by σ²/(σ² + μ²) > 1 − 6e-5 there (no tracking cost), while near a singular J_M it caps the joint speed at |v|/(2μ)
MU = 1e-3
P_A_O = (0.0, 0.0, 1.8)                                    # (4.22a), m
HANDS = ('left', 'right')                                  # hand 1, hand 2
_X, _Y, _Z = np.eye(3)
R_1_O = np.column_stack([_Z, _X, _Y])                      # Fig. 4.14: hand 1 at φ = 0
PREMULTIPLY = (qu.from_axis_angle(_X, math.pi / 2), qu.from_axis_angle(_X, -math.pi / 2))   # C_1, C_2
# q_M (D.3a) near the hand poses of case 1 at t = 0: of 150 Newton solutions from random seeds, the 8 whose
# arms' 6 x 8 Jacobians have the largest smallest singular value were run through the three cases, and this
# one needed the lowest largest joint speed (docs/cooperative.md#421-3-d-experiment)
SEED = (-0.43514, -2.36764, 1.28041, -0.63844, -1.10299, 0.1236, -1.24993, 2.6265,
        -1.08659, 1.41302, -0.13788, -1.08817, -2.47814, 1.1464, -0.87471)


class Case(NamedTuple):
    m: np.ndarray      # direction of the line (unit)
    r: np.ndarray      # axis of the rotation (unit)
    label: str


CASES = {1: Case(np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0), _Z, 'Y-Z motion, rotation about z'),
         2: Case(np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0), _X, 'X-Y motion, rotation about x'),
         3: Case(np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0), _Y, 'X-Y motion, rotation about y')}


def _case(case) -> Case:
    if case not in CASES:
        raise ValueError(f'case: expected one of {sorted(CASES)}, got {case!r}')
    return CASES[case]


class Dia10Hands:
    """The DIA10 tree's two hands: poses (p, Q) with Q premultiplied by C_i (``premultiply``, default
    :data:`PREMULTIPLY`; the identity for the hands' own frames), J_M (D.3b), manipulability."""

    def __init__(self, tree=None, premultiply=PREMULTIPLY):
        self.tree = tree if tree is not None else load_tree('motoman_dia10')
        self.chains = [self.tree.chain(b) for b in HANDS]
        self.columns = [self.tree.branch_indices(b) for b in HANDS]
        self.n = self.tree.n
        self._C = [qu.to_matrix(C) for C in premultiply]

    def state(self, q):
        """([(p_1, Q_1 C_1), (p_2, Q_2 C_2)], J_M (12 x n), manipulability (2,)): w_i = sqrt(det(J_pi J_piᵀ))
        of each arm's position rows (the measure of :meth:`ArmDescription.manipulability`)."""
        hands, rows = [], []
        for chain, c, C in zip(self.chains, self.columns, self._C):
            F = chain.frame_transforms(q[c])
            hands.append((F[-1, :3, 3].copy(), qu.from_matrix(F[-1, :3, :3] @ C)))
            rows.append(cs.joint_space_jacobian(cs.hand_jacobian(chain, None, frames=F), c, self.n))
        w = [manipulability(J[:3]) for J in rows]
        return hands, np.vstack(rows), np.array(w)


class Reference(NamedTuple):
    p_a: np.ndarray
    Q_a: np.ndarray
    p_r: np.ndarray
    Q_r: np.ndarray
    v_a: np.ndarray    # [ṗ_a; ω_a]
    v_r: np.ndarray    # [ṗ_r; ω_r]


def reference(case, t, p_a_o=P_A_O) -> Reference:
    """The absolute/relative reference (4.22)-(4.27) of ``case`` at the run's times t (s, scalar or array;
    τ = t + 4 s); each field has t's shape followed by its own."""
    c = _case(case)
    t = qu.finite_array('t', t, ())
    tau = t[..., None] + T_START
    s, co = np.sin(OMEGA * tau), np.cos(OMEGA * tau)
    phi, phidot = math.pi / 8 * s[..., 0], math.pi / 8 * OMEGA * co
    Q_phi = qu.from_axis_angle(c.r, phi)
    Q_a = qu.product(Q_phi, qu.product(qu.from_matrix(R_1_O), PREMULTIPLY[0]))
    p_r = qu.rotate(Q_phi, L_C * _Y)
    w_a = phidot * c.r
    p_a = qu.finite_array('p_a_o', p_a_o, (3,)) + D * s * c.m
    return Reference(p_a, Q_a, p_r, np.broadcast_to(qu.IDENTITY, Q_a.shape).copy(),
                     np.concatenate([D * OMEGA * co * c.m, w_a], axis=-1),
                     np.concatenate([np.cross(w_a, p_r), np.zeros_like(p_r)], axis=-1))


def hand_references(ref: Reference):
    """[(p_i^d, Q_i^d C_i, v_i^d)] of hand 1 and 2 for a reference: (1.15a)-(1.16) and their velocity form."""
    h = cs.hand_poses(ref.p_a, ref.Q_a, ref.p_r, ref.Q_r)
    v = cs.hand_velocities(ref.v_a, ref.v_r)
    return [(h.p_1, h.Q_1, v[0]), (h.p_2, h.Q_2, v[1])]


def initial_joints(robot: Dia10Hands, case, p_a_o=P_A_O, seed=SEED, iterations: int = 100) -> np.ndarray:
    """q_M with the hands at the case's poses at t = 0, by Newton steps q ← q − J_M† [p̃; 2 Q̃_v] from ``seed``."""
    hands_d = hand_references(reference(case, 0.0, p_a_o))
    q = qu.finite_array('seed', seed, (robot.n,)).copy()
    for _ in range(iterations):
        hands, J, _ = robot.state(q)
        e = np.concatenate([np.concatenate([p - pd, 2.0 * qu.error_vector(Q, Qd)])
                            for (p, Q), (pd, Qd, _) in zip(hands, hands_d)])
        if np.abs(e).max() < 1e-13:
            return q
        q = q - ck.joint_velocity(J, e, MU if np.abs(e).max() > 1e-4 else 0.0)
    raise ValueError(f'case {case}: no joint solution for the hand poses at p_a° = {tuple(p_a_o)} '
                     '(out of reach?)')


class Run3D(NamedTuple):
    t: np.ndarray               # (N,) s
    q: np.ndarray               # (N, 15) q_M, rad
    qdot: np.ndarray            # (N, 15) rad/s, the command applied over [t_k, t_k + h)
    e_p: np.ndarray             # (N, 2, 3) [p̃_a, p̃_r], m
    e_o: np.ndarray             # (N, 2, 3) [Q̃_v,a, Q̃_v,r] of Q̃ = Q ∗ (Q^d)⁻¹, Q̃_s >= 0
    e_hands: np.ndarray         # (N, 2, 6) hand errors [p̃_i; Q̃_v,i] (4.28)
    manipulability: np.ndarray  # (N, 2) hand 1 (left), hand 2 (right)


def run(case, h: float = 1e-3, duration: float = 40.0, K_p: float = K_P, K_o: float = K_O, mu: float = MU,
        robot=None, p_a_o=P_A_O, q0=None) -> Run3D:
    """Case 1, 2 or 3 of 4.2.1 at integration step h (s) for ``duration`` s with gains K_p, K_o and damping μ
    of J_M†.  q0 (15,) overrides the initial joints (default: zero pose error)."""
    _case(case)
    if not (h > 0.0 and math.isfinite(h)) or not (duration > 0.0 and math.isfinite(duration)):
        raise ValueError(f'h and duration must be finite and > 0, got {h!r}, {duration!r}')
    robot = robot if robot is not None else Dia10Hands()
    q = initial_joints(robot, case, p_a_o) if q0 is None else qu.finite_array('q0', q0, (robot.n,))
    if q.shape != (robot.n,):
        raise ValueError(f'q0: expected the {robot.n} joints q_M (D.3a), got shape {q.shape}')
    q = q.copy()
    t = np.arange(int(round(duration / h)) + 1) * h
    ref = reference(case, t, p_a_o)               # the reference does not depend on the state
    hands_d = hand_references(ref)
    out = {k: [] for k in ('q', 'qdot', 'p', 'Q', 'e_hands', 'manipulability')}
    for k in range(len(t)):
        hands, J_M, w = robot.state(q)
        e = [(p - pd[k], qu.error_vector(Q, Qd[k])) for (p, Q), (pd, Qd, _) in zip(hands, hands_d)]
        v = np.concatenate([ck.twist_command(vd[k, :3], vd[k, 3:], ep, eo, K_p, K_o)
                            for (ep, eo), (_, _, vd) in zip(e, hands_d)])
        qdot = ck.joint_velocity(J_M, v, mu)
        for name, val in (('q', q.copy()), ('qdot', qdot), ('p', [hp[0] for hp in hands]),
                          ('Q', [hp[1] for hp in hands]), ('e_hands', [np.concatenate(ei) for ei in e]),
                          ('manipulability', w)):
            out[name].append(val)
        q = q + h * qdot
    p, Q = np.array(out.pop('p')), np.array(out.pop('Q'))
    x = cs.absolute_relative(p[:, 0], Q[:, 0], p[:, 1], Q[:, 1])
    e_p = np.stack([x.p_a - ref.p_a, x.p_r - ref.p_r], axis=1)
    e_o = np.stack([qu.error_vector(x.Q_a, ref.Q_a), qu.error_vector(x.Q_r, ref.Q_r)], axis=1)
    return Run3D(t=t, e_p=e_p, e_o=e_o, **{k: np.array(v) for k, v in out.items()})


def angle(Q_v) -> np.ndarray:
    """The rotation angle 2 asin(|Q̃_v|) (rad) of an error quaternion's vector part (Q̃_s >= 0)."""
    return 2.0 * np.arcsin(np.minimum(np.linalg.norm(Q_v, axis=-1), 1.0))


def metrics(r: Run3D, since: float = 0.0) -> dict:
    """position_error_max (m: the larger of |p̃_a|, |p̃_r|), orientation_error_max (rad: the larger rotation
    angle of Q̃_a, Q̃_r), joint_speed_max (rad/s), manipulability per arm {min, mean, max}, over t >= since."""
    return pose_metrics(r.t, r.e_p, r.e_o, r.qdot, r.manipulability, since)


def pose_metrics(t, e_p, e_o, qdot, w, since: float = 0.0) -> dict:
    """The cooperative experiments' metrics over t >= since of position errors e_p (N, k, 3), error quaternion
    vector parts e_o (N, k, 3), joint velocities qdot (N, n) and each arm's manipulability w (N, 2): the
    largest |e_p| and rotation angle, the largest |q̇_j|, and w's min/mean/max per arm of :data:`HANDS`."""
    k = t >= since - 1e-12
    if not k.any():
        raise ValueError(f'since = {since} s is after the end of the run ({t[-1]} s)')
    w = w[k]
    return {'position_error_max': float(np.linalg.norm(e_p[k], axis=-1).max()),
            'orientation_error_max': float(angle(e_o[k]).max()),
            'joint_speed_max': float(np.abs(qdot[k]).max()),
            'manipulability': {b: {'min': float(w[:, i].min()), 'mean': float(w[:, i].mean()),
                                   'max': float(w[:, i].max())} for i, b in enumerate(HANDS)}}
