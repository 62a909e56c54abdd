"""Linearly parameterised DH kinematics: Z, W, F regressors (thesis 3.8, 3.9, 3.12, 3.34).

For standard DH, T_{j,j+1} = Rz(θ_j + q_j) Tz(d_j) Tx(a_j) Rx(α_j), the end-effector
position (origin of DH frame n) in the world is

    p(q) = p_B + Σ_j ( d_j z_j + a_j x_{j+1} ) + Σ_{j prismatic} q_j z_j

where z_j is the z axis of DH frame j and x_{j+1} the x axis of frame j+1 (Rx(α_j)
leaves x unchanged, so x_{j+1} = R_j Rz(θ_j + q_j) e_x), all expressed in the world:
R_0 = R_B.  The axes depend on q, α, θ and the base rotation only, never on the
lengths, so with b = (the structurally nonzero d_j, a_j, in order d1, a1, ..., dn, an)

    p = Z(q) b + p_k(q)                                              (3.8)

with the columns of Z the corresponding axes z_j / x_{j+1}, and the *known* part
p_k(q) = p_B + Σ_{prismatic} q_j z_j (just the base translation p_B for a revolute
arm).  The base enters exactly like this: its rotation R_B rotates every axis, its
translation p_B is a known additive offset (thesis (4.32): "+ B_i"); neither is
estimated.

Derivatives: a revolute joint m rotates every axis of the frames beyond it, so with
D[:, m, k] = ∂Z_{:,k}/∂q_m = z_m × Z_{:,k} (if m is revolute and precedes the frame
of column k, else 0):

    J(q; b)   = D b + J_k                 position Jacobian (3 x n)
    W(q, q̇) b = J q̇ - J_k q̇,   W = Σ_m D[:, m, :] q̇_m           (3.9), (3.12)
    F(q, f) b = Jᵀ f - J_kᵀ f, F[m, k] = D[:, m, k]ᵀ f           (3.34)

J_k = ∂p_k/∂q is zero for revolute arms (then W b = J q̇ and F b = Jᵀ f exactly).

Task axes: ``task_axes=[0, 1]`` keeps only the world x, y rows (for planar arms in the
horizontal plane, whose z row is identically zero so J Jᵀ would be singular in 3-D).
Every output then has m = len(task_axes) rows; force arguments may be given either in
the task coordinates (length m) or as full world 3-vectors.

One configuration at a time; the hot path uses (n, 3) arrays of axes rather than the
(3, n, ℓ) tensor D, which is only built on demand. The per-configuration arithmetic is
compiled (:mod:`.kernels`); this module checks shapes and holds the arm's constants.
"""

from __future__ import annotations

import numpy as np

from . import kernels as _k

__all__ = ['ArmKinematics', 'KinematicTerms', 'parse_task_axes']

_AXIS_NAMES = {'x': 0, 'y': 1, 'z': 2}


def parse_task_axes(task_axes) -> tuple:
    """``None`` -> (0, 1, 2); accepts indices or 'x'/'y'/'z' letters (e.g. 'xy')."""
    if task_axes is None:
        return (0, 1, 2)
    if isinstance(task_axes, str):
        task_axes = list(task_axes)
    out = []
    for a in task_axes:
        if isinstance(a, str):
            if a.lower() not in _AXIS_NAMES:
                raise ValueError(f'task axis {a!r} is not one of x, y, z')
            a = _AXIS_NAMES[a.lower()]
        a = int(a)
        if a not in (0, 1, 2):
            raise ValueError(f'task axis index {a} is not 0, 1 or 2')
        out.append(a)
    if not out or len(set(out)) != len(out):
        raise ValueError(f'task_axes must be distinct axes, got {task_axes!r}')
    return tuple(out)


_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of two (k, 3) arrays (einsum with the Levi-Civita tensor)."""
    return np.einsum('ijk,nj,nk->ni', _EPS, a, b)


def _vector(x) -> np.ndarray:
    """x as a C-contiguous, writeable float64 array (the one array type the kernels are compiled for)."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.array(x, dtype=float)


class KinematicTerms:
    """The axes of one configuration, from :meth:`ArmKinematics.terms`; Z, J, W, F, J̇ follow cheaply.

    Attributes: Z (m, ℓ) and p_known (m,) with p = Z b + p_known (3.8); z (n, 3) joint axes
    z_0..z_{n-1} and V (L, 3) the columns' axes (ℓ parameters, then prismatic joints), both
    in the world; qdot and the column / joint angular-velocity terms Vdot, zdot if q̇ was given.
    The arithmetic is compiled (:mod:`.kernels`).
    """

    __slots__ = ('kin', 'q', 'qdot', 'z', 'V', 'Z', 'p_known', 'Vdot', 'zdot', '_qp', '_qdp')

    # ---------------------------------------------------------------- (3.8), (3.11)
    def position(self, b) -> np.ndarray:
        """p = Z b + p_known  (3.8); with b̂: p̂ of (3.11)."""
        return self.Z @ np.asarray(b, float) + self.p_known

    # ---------------------------------------------------------------- Jacobians
    def jacobian(self, b) -> np.ndarray:
        """J(q; b) (m x n); with b̂ this is Ĵ of (3.12)."""
        k = self.kin
        return _k.jacobian(self.z, self.V, k.cmask, _vector(b), self._qp, k.prismatic_idx, k.sel)

    @property
    def J_known(self) -> np.ndarray:
        """∂p_known/∂q (m x n), zero for revolute arms: J = D b + J_known."""
        k = self.kin
        if not k.np_:
            return np.zeros((k.m, k.n))
        return self.jacobian(np.zeros(k.l))

    def jacobian_from_parameters_only(self, b) -> np.ndarray:
        """D(q) b, the part of J linear in b (with b = b̂̇: the b̂-rate term of d/dt Ĵ)."""
        k = self.kin
        return _k.jacobian_from_parameters_only(self.z, self.V, k.cmask, _vector(b), k.np_, k.sel)

    def jacobian_derivative(self, b) -> np.ndarray:
        """J̇(q, q̇; b) for constant b (m x n): column m is ż_m × r_m + z_m × ṙ_m."""
        if self.Vdot is None:
            raise ValueError('jacobian_derivative needs terms(q, qdot) computed with qdot')
        k = self.kin
        return _k.jacobian_derivative(self.z, self.V, self.zdot, self.Vdot, k.cmask, _vector(b), self._qp,
                                      self._qdp, k.prismatic_idx, k.sel)

    # ---------------------------------------------------------------- regressors
    def W(self, qdot=None) -> np.ndarray:
        """W(q, q̇) with W b = J q̇ - J_known q̇  (3.9), (m x ℓ): column k is ω_frame(k) × V_k."""
        k = self.kin
        if qdot is None:
            if self.Vdot is None:
                raise ValueError('W needs a joint velocity')
            Vd = self.Vdot
        else:
            Vd = _k.column_rates(_vector(qdot), self.z, self.V, k._rev_f, k.col_frame, False)[0]
        return _k.regressor_W(Vd, k.l, k.sel)

    def F(self, f) -> np.ndarray:
        """F(q, f) with F b = Jᵀ f - J_knownᵀ f  (3.34), (n x ℓ): F[m, k] = (z_m × V_k)·f = (f × z_m)·V_k.

        f is a world 3-vector or, with task axes, an m-vector in task coordinates.
        """
        k = self.kin
        return _k.regressor_F(self.z, self.V, k.cmask, k.world_force(f), k.l)

    @property
    def D(self) -> np.ndarray:
        """∂Z/∂q as a tensor (m, n, ℓ): D[:, j, k] = ∂Z_{:,k}/∂q_j = z_j × Z_{:,k} (masked)."""
        k = self.kin
        n, l = k.n, k.l
        zz = np.repeat(self.z, l, axis=0)
        VV = np.tile(self.V[:l], (n, 1))
        Dm = (_cross(zz, VV).reshape(n, l, 3) * k.cmask[:, :l, None])
        D3 = np.moveaxis(Dm, -1, 0)
        return D3[k.sel] if k.m != 3 else D3


class ArmKinematics:
    """Fast Z/W/F/J evaluation for one ArmDescription (only α, θ, joint kinds, base and the
    structure of b are used: the lengths themselves are the parameters b).

    Parameters
    ----------
    arm : coop_teleop_description.ArmDescription
    task_axes : None (x, y, z) or e.g. [0, 1] / 'xy'
    """

    def __init__(self, arm, task_axes=None):
        self.arm = arm
        self.n = n = arm.n
        self.axes = parse_task_axes(task_axes)
        self.m = len(self.axes)
        self.sel = np.array(self.axes)
        self.alpha = np.array([j.alpha for j in arm.joints])
        self.theta = np.array([j.theta for j in arm.joints])
        self.revolute = np.array([j.kind == 'revolute' for j in arm.joints])
        self._rev_f = self.revolute.astype(float)
        self.prismatic_idx = np.flatnonzero(~self.revolute)
        self.np_ = len(self.prismatic_idx)
        self.R_base = np.array(arm.base[:3, :3])
        self.p_base = np.array(arm.base[:3, 3])
        self.b_nominal = arm.kinematic_parameters()
        self.param_names = arm.kinematic_parameter_names
        self.l = len(self.param_names)
        # columns: first the ℓ parameters (d_j -> z_j, a_j -> x_{j+1}), then one per prismatic joint (q_j z_j)
        col_frame, col_is_x = [], []
        for j, kind in self.param_names:
            col_frame.append(j if kind == 'd' else j + 1)
            col_is_x.append(kind == 'a')
        for j in self.prismatic_idx:
            col_frame.append(int(j))
            col_is_x.append(False)
        self.col_frame = np.array(col_frame, dtype=int)
        self._col_axis = np.array([0 if isx else 2 for isx in col_is_x], dtype=int)
        # cmask[j, k] = 1 if revolute joint j moves column k (j < frame of k)
        self.cmask = (self.revolute[:, None] & (np.arange(n)[:, None] < self.col_frame[None, :])).astype(float)
        self._ca, self._sa = np.cos(self.alpha), np.sin(self.alpha)
        ca, sa = self._ca, self._sa
        self._Cc = np.zeros((n, 3, 3))
        self._Cc[:, 0, 0] = 1.0
        self._Cc[:, 1, 1] = ca
        self._Cc[:, 1, 2] = -sa
        self._Cs = np.zeros((n, 3, 3))
        self._Cs[:, 0, 1] = -ca
        self._Cs[:, 0, 2] = sa
        self._Cs[:, 1, 0] = 1.0
        self._C0 = np.zeros((n, 3, 3))
        self._C0[:, 2, 1] = sa
        self._C0[:, 2, 2] = ca
        _k.warm()

    # ------------------------------------------------------------------ core
    def _check_q(self, q, name='q') -> np.ndarray:
        q = _vector(q)
        if q.shape != (self.n,):
            raise ValueError(f'{self.arm.name}: {name} must have shape ({self.n},), got {q.shape}')
        return q

    def rotations(self, q) -> np.ndarray:
        """World orientations R_0..R_n of the DH frames, shape (n+1, 3, 3)."""
        q = self._check_q(q)
        return _k.rotations(q, self.theta, self._rev_f, self._Cc, self._Cs, self._C0, self.R_base)

    def world_force(self, f) -> np.ndarray:
        """A world 3-vector, or a task m-vector placed in the task rows of a world 3-vector."""
        f = _vector(f)
        if f.shape[-1] != 3:
            f3 = np.zeros(3)
            f3[self.sel] = f
            return f3
        return f

    def terms(self, q, qdot=None) -> KinematicTerms:
        """Axes of one configuration (see KinematicTerms); pass q̇ for W and J̇."""
        q = self._check_q(q)
        t = KinematicTerms()
        t.kin = self
        t.q = q
        t._qp = q[self.prismatic_idx]
        has_qdot = qdot is not None
        qd = self._check_q(qdot, 'qdot') if has_qdot else q
        t.z, t.V, t.Z, t.p_known, Vdot, zdot = _k.kin_terms(
            q, qd, has_qdot, self.theta, self._rev_f, self._Cc, self._Cs, self._C0, self.R_base, self.p_base,
            self.col_frame, self._col_axis, self.prismatic_idx, self.l, self.sel)
        if has_qdot:
            t.qdot, t._qdp, t.Vdot, t.zdot = qd, qd[self.prismatic_idx], Vdot, zdot
        else:
            t.qdot = t.Vdot = t.zdot = t._qdp = None
        return t

    # ------------------------------------------------------------------ convenience wrappers
    def regressor_Z(self, q) -> np.ndarray:
        """Z(q) of (3.8), shape (m, ℓ): p = Z(q) b + p_known(q)."""
        return self.terms(q).Z

    def known_position(self, q) -> np.ndarray:
        """p_known(q): base translation (+ prismatic q_j z_j), the part of p not in Z b."""
        return self.terms(q).p_known

    def position(self, q, b=None) -> np.ndarray:
        """End-effector position p = Z(q) b + p_known(q) (3.8); b defaults to the arm's own."""
        return self.terms(q).position(self.b_nominal if b is None else self._check_b(b))

    def jacobian(self, q, b=None) -> np.ndarray:
        """Position Jacobian J(q; b) (m x n)."""
        return self.terms(q).jacobian(self.b_nominal if b is None else self._check_b(b))

    def regressor_W(self, q, qdot) -> np.ndarray:
        """W(q, q̇) of (3.9): W b = J(q; b) q̇ (revolute arms), shape (m, ℓ)."""
        return self.terms(q, qdot).W()

    def regressor_F(self, q, f) -> np.ndarray:
        """F(q, f) of (3.34): F b = J(q; b)ᵀ f (revolute arms), shape (n, ℓ)."""
        f = np.asarray(f, float)
        if f.shape not in ((3,), (self.m,)):
            raise ValueError(f'f must have shape (3,) or ({self.m},), got {f.shape}')
        return self.terms(q).F(f)

    def jacobian_derivative(self, q, qdot, b=None) -> np.ndarray:
        """J̇(q, q̇; b) for constant b (m x n)."""
        return self.terms(q, qdot).jacobian_derivative(self.b_nominal if b is None else self._check_b(b))

    def _check_b(self, b) -> np.ndarray:
        b = np.asarray(b, float)
        if b.shape != (self.l,):
            raise ValueError(f'{self.arm.name}: b must have shape ({self.l},), got {b.shape}')
        return b
