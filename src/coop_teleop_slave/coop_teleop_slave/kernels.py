"""Compiled per-tick arithmetic of the slave arm controller (numba, IEEE: no fastmath).

The controller's tick is a few hundred operations on 3-vectors and 3x3 matrices; as
numpy calls each costs ~1 µs of dispatch, so the maths of :mod:`.kinematics` (Z, J, J̇,
W, F of (3.8), (3.9), (3.12), (3.34)) and of the torque law of :mod:`.cooperative`
((3.14)–(3.20), (3.38)–(3.47)) is written here once as plain loops and compiled. The
Python classes check their inputs (shapes, finiteness) and call these kernels; Pinocchio's
regressor stays a Python call between :func:`torque_cascade` and :func:`torque_finish`.

Sums run in index order with no fused multiply-add, so a result does not depend on the
machine's BLAS. The compiled code is cached on disk (``cache=True``): beside this file in
``__pycache__`` when that is writable, else numba's user-wide cache; when neither is,
``NUMBA_CACHE_DIR`` (set here before numba is imported, unless the caller set it) points
to a directory in the temporary directory.
"""

from __future__ import annotations

import os
import sys
import tempfile


def fallback_cache_dir(here: str, user_cache: str, writable=os.access) -> str | None:
    """The NUMBA_CACHE_DIR to set when neither of numba's own cache places, ``here/__pycache__``
    (beside the sources) and ``user_cache/numba``, can be written; None when one can.
    ``writable(path, os.W_OK)`` is asked of a place or its nearest existing parent."""
    def can_write(path):
        while not os.path.exists(path):
            parent = os.path.dirname(path)
            if parent == path:
                return False
            path = parent
        return os.path.isdir(path) and writable(path, os.W_OK)

    if can_write(os.path.join(here, '__pycache__')) or can_write(os.path.join(user_cache, 'numba')):
        return None
    return os.path.join(tempfile.gettempdir(), f'coop_teleop_numba_{os.getuid()}')


def _pick_cache_dir() -> None:
    if os.environ.get('NUMBA_CACHE_DIR'):
        return
    user_cache = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    chosen = fallback_cache_dir(os.path.dirname(os.path.abspath(__file__)), user_cache)
    if chosen is not None:
        os.environ['NUMBA_CACHE_DIR'] = chosen
        if 'numba' in sys.modules:                # imported before this module: read the setting again
            sys.modules['numba'].core.config.reload_config()


_pick_cache_dir()

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

__all__ = ['rotations', 'kin_terms', 'column_rates', 'jacobian', 'jacobian_from_parameters_only',
           'jacobian_derivative', 'regressor_W', 'regressor_F', 'inverse_spd_small', 'adaptation_rate',
           'kinematic_law_terms', 'torque_layout', 'torque_cascade', 'law_commit', 'torque_finish',
           'contact_forces', 'warm', 'fallback_cache_dir', 'TORQUE_BLOCKS', 'LAW_CODES', 'SINGULAR_NONE',
           'SINGULAR_SCALE', 'SINGULAR_DET']

jit = njit(cache=True, nogil=True)

LAW_CODES = {'none': 0, 'gradient': 1, 'composite': 2, 'combined': 3}
SINGULAR_NONE, SINGULAR_SCALE, SINGULAR_DET = 0, 1, 2      # status of inverse_spd_small


# ---------------------------------------------------------------------------- small vector helpers
@jit
def _cross_into(out, i, a, ia, b, ib):
    """out[i] = a[ia] × b[ib] (rows of (k, 3) arrays)."""
    a0, a1, a2 = a[ia, 0], a[ia, 1], a[ia, 2]
    b0, b1, b2 = b[ib, 0], b[ib, 1], b[ib, 2]
    out[i, 0] = a1 * b2 - a2 * b1
    out[i, 1] = a2 * b0 - a0 * b2
    out[i, 2] = a0 * b1 - a1 * b0


@jit
def _matvec(A, x):
    """A x, sums in index order."""
    r, c = A.shape
    out = np.zeros(r)
    for i in range(r):
        s = 0.0
        for k in range(c):
            s += A[i, k] * x[k]
        out[i] = s
    return out


@jit
def _matTvec(A, x):
    """Aᵀ x, sums in index order."""
    r, c = A.shape
    out = np.zeros(c)
    for j in range(c):
        s = 0.0
        for k in range(r):
            s += A[k, j] * x[k]
        out[j] = s
    return out


@jit
def _dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@jit
def _rows(J3, sel):
    """The task rows ``sel`` of a (3, n) array."""
    m = sel.shape[0]
    out = np.empty((m, J3.shape[1]))
    for i in range(m):
        out[i, :] = J3[sel[i], :]
    return out


# ---------------------------------------------------------------------------- kinematics (3.8)
@jit
def column_rates(qd, z, V, rev_f, col_frame, joints):
    """(Vdot, zdot): ω_frame(k) × V_k and ω_j × z_j with ω_f = Σ_{revolute j < f} q̇_j z_j
    (zdot is (0, 3) when ``joints`` is False)."""
    n = z.shape[0]
    omega = np.zeros((n + 1, 3))
    for j in range(n):
        w = qd[j] * rev_f[j]
        for r in range(3):
            omega[j + 1, r] = omega[j, r] + w * z[j, r]
    L = V.shape[0]
    Vdot = np.empty((L, 3))
    for k in range(L):
        _cross_into(Vdot, k, omega, col_frame[k], V, k)
    zdot = np.empty((n if joints else 0, 3))
    if joints:
        for j in range(n):
            _cross_into(zdot, j, omega, j, z, j)
    return Vdot, zdot


@jit
def rotations(q, theta, rev_f, Cc, Cs, C0, R_base):
    """World orientations R_0..R_n of the DH frames (n+1, 3, 3): R_0 = R_B,
    R_{j+1} = R_j (cos θ_j C_c + sin θ_j C_s + C_0) = R_j Rz(θ_j) Rx(α_j), θ_j = θ_j⁰ + q_j (revolute)."""
    n = q.shape[0]
    R = np.empty((n + 1, 3, 3))
    R[0] = R_base
    A = np.empty((3, 3))
    for j in range(n):
        th = theta[j] + rev_f[j] * q[j]
        c, s = np.cos(th), np.sin(th)
        for a in range(3):
            for b in range(3):
                A[a, b] = c * Cc[j, a, b] + s * Cs[j, a, b] + C0[j, a, b]
        for a in range(3):
            for b in range(3):
                R[j + 1, a, b] = R[j, a, 0] * A[0, b] + R[j, a, 1] * A[1, b] + R[j, a, 2] * A[2, b]
    return R


@jit
def kin_terms(q, qdot, has_qdot, theta, rev_f, Cc, Cs, C0, R_base, p_base, col_frame, col_axis, pidx, l, sel):
    """The axes of one configuration: z (n, 3), V (L, 3), Z (m, ℓ), p_known (m,) of (3.8) and,
    with q̇, Vdot, zdot (else (0, 3) arrays), from the frames of :func:`rotations`."""
    n = q.shape[0]
    R = rotations(q, theta, rev_f, Cc, Cs, C0, R_base)
    z = np.empty((n, 3))
    for j in range(n):
        for r in range(3):
            z[j, r] = R[j, r, 2]
    L = col_frame.shape[0]
    V = np.empty((L, 3))
    for k in range(L):
        for r in range(3):
            V[k, r] = R[col_frame[k], r, col_axis[k]]
    pk3 = p_base.copy()
    for i in range(pidx.shape[0]):
        for r in range(3):
            pk3[r] += q[pidx[i]] * V[l + i, r]
    m = sel.shape[0]
    Z = np.empty((m, l))
    p_known = np.empty(m)
    for i in range(m):
        p_known[i] = pk3[sel[i]]
        for k in range(l):
            Z[i, k] = V[k, sel[i]]
    if has_qdot:
        Vdot, zdot = column_rates(qdot, z, V, rev_f, col_frame, True)
    else:
        Vdot, zdot = np.empty((0, 3)), np.empty((0, 3))
    return z, V, Z, p_known, Vdot, zdot


@jit
def _weighted_sum(cmask, c, V):
    """r[j] = Σ_k cmask[j, k] c_k V_k: the columns beyond joint j, weighted (n, 3)."""
    n, L = cmask.shape
    r = np.zeros((n, 3))
    for j in range(n):
        for k in range(L):
            w = cmask[j, k] * c[k]
            for a in range(3):
                r[j, a] += w * V[k, a]
    return r


@jit
def _J3(z, cmask, c, V):
    """Σ_k c_k ∂V_k/∂q: column j = z_j × Σ_{k after joint j} c_k V_k  (3, n)."""
    r = _weighted_sum(cmask, c, V)
    n = z.shape[0]
    zr = np.empty((n, 3))
    for j in range(n):
        _cross_into(zr, j, z, j, r, j)
    return zr.T.copy()


@jit
def _coeffs(b, qp, with_q):
    """(b, q_prismatic) or (b, 0): the coefficients of the columns V (ℓ parameters, then prismatic joints)."""
    l, npr = b.shape[0], qp.shape[0]
    c = np.zeros(l + npr)
    c[:l] = b
    if with_q:
        c[l:] = qp
    return c


@jit
def jacobian(z, V, cmask, b, qp, pidx, sel):
    """J(q; b) (m x n) = D b + J_known; with b̂ this is Ĵ of (3.12)."""
    J = _J3(z, cmask, _coeffs(b, qp, True), V)
    for i in range(pidx.shape[0]):
        for a in range(3):
            J[a, pidx[i]] += z[pidx[i], a]
    return _rows(J, sel)


@jit
def jacobian_from_parameters_only(z, V, cmask, b, npr, sel):
    """D(q) b, the part of J linear in b (with b = b̂̇: the b̂-rate term of d/dt Ĵ)."""
    return _rows(_J3(z, cmask, _coeffs(b, np.zeros(npr), False), V), sel)


@jit
def jacobian_derivative(z, V, zdot, Vdot, cmask, b, qp, qdp, pidx, sel):
    """J̇(q, q̇; b) for constant b (m x n): column j is ż_j × r_j + z_j × ṙ_j."""
    c = _coeffs(b, qp, True)
    r = _weighted_sum(cmask, c, V)
    rdot = _weighted_sum(cmask, c, Vdot)
    npr = pidx.shape[0]
    if npr:
        rdot = rdot + _weighted_sum(cmask, _coeffs(np.zeros(b.shape[0]), qdp, True), V)
    n = z.shape[0]
    t1 = np.empty((n, 3))
    t2 = np.empty((n, 3))
    for j in range(n):
        _cross_into(t1, j, zdot, j, r, j)
        _cross_into(t2, j, z, j, rdot, j)
    Jd = (t1 + t2).T.copy()
    for i in range(npr):
        for a in range(3):
            Jd[a, pidx[i]] += zdot[pidx[i], a]
    return _rows(Jd, sel)


@jit
def regressor_W(Vd, l, sel):
    """W (m x ℓ) of (3.9) from the column rates: column k is ω_frame(k) × V_k."""
    m = sel.shape[0]
    W = np.empty((m, l))
    for i in range(m):
        for k in range(l):
            W[i, k] = Vd[k, sel[i]]
    return W


@jit
def regressor_F(z, V, cmask, f3, l):
    """F(q, f) (n x ℓ) of (3.34): F[j, k] = (z_j × V_k)·f = (f × z_j)·V_k (masked)."""
    n = z.shape[0]
    f0, f1, f2 = f3[0], f3[1], f3[2]
    F = np.zeros((n, l))
    for j in range(n):
        z0, z1, z2 = z[j, 0], z[j, 1], z[j, 2]
        g0 = f1 * z2 - f2 * z1
        g1 = f2 * z0 - f0 * z2
        g2 = f0 * z1 - f1 * z0
        for k in range(l):
            if cmask[j, k] != 0.0:
                F[j, k] = cmask[j, k] * (g0 * V[k, 0] + g1 * V[k, 1] + g2 * V[k, 2])
    return F


# ---------------------------------------------------------------------------- the laws' algebra
@jit
def inverse_spd_small(A):
    """(A⁻¹, status, relative det) of a symmetric m x m matrix, m <= 3, in closed form (adjugate
    / determinant). status: SINGULAR_NONE, SINGULAR_SCALE (trace zero or not finite) or
    SINGULAR_DET (relative determinant below 1e-12); A⁻¹ is zero unless the status is SINGULAR_NONE."""
    m = A.shape[0]
    inv = np.zeros((m, m))
    scale = 0.0
    for i in range(m):
        scale += A[i, i]
    scale = scale / m
    if not (scale > 0.0) or not np.isfinite(scale):
        return inv, SINGULAR_SCALE, 0.0
    if m == 1:
        inv[0, 0] = 1.0 / A[0, 0]
        return inv, SINGULAR_NONE, 1.0
    if m == 2:
        a, b, d = A[0, 0], A[0, 1], A[1, 1]
        det = a * d - b * b
        rel = det / scale ** 2
        if det <= 1e-12 * scale * scale:
            return inv, SINGULAR_DET, rel
        inv[0, 0], inv[0, 1], inv[1, 0], inv[1, 1] = d / det, -b / det, -b / det, a / det
        return inv, SINGULAR_NONE, rel
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 1], A[1, 2], A[2, 2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    rel = det / scale ** 3
    if det <= 1e-12 * scale ** 3:
        return inv, SINGULAR_DET, rel
    inv[0, 0], inv[0, 1], inv[0, 2] = c00 / det, c01 / det, c02 / det
    inv[1, 0], inv[1, 1], inv[1, 2] = c01 / det, c11 / det, c12 / det
    inv[2, 0], inv[2, 1], inv[2, 2] = c02 / det, c12 / det, c22 / det
    return inv, SINGULAR_NONE, rel


@jit
def _gram(J, damp_eye):
    """Ĵ Ĵᵀ + μ² I."""
    m, n = J.shape
    A = np.empty((m, m))
    for i in range(m):
        for k in range(m):
            s = 0.0
            for j in range(n):
                s += J[i, j] * J[k, j]
            A[i, k] = s + damp_eye[i, k]
    return A


@jit
def adaptation_rate(law, Gamma_k, gamma_eps, Z, eps, force_term, Wt_f):
    """b̂̇ of the kinematic law code (LAW_CODES): 0 frozen, 1 Γ_k·force_term (3.13),
    2 Γ_k (γ_ε Zᵀ ε + force_term) ((3.15) / (3.42)), 3 the same + Wᵀ(q, q̇) f̃ (after (3.51));
    ``Wt_f`` = Wᵀ f̃ is read only by law 3."""
    l = Gamma_k.shape[0]
    if law == 0:
        return np.zeros(l)
    if law == 1:
        return _matvec(Gamma_k, force_term)
    rate = gamma_eps * _matTvec(Z, eps) + force_term
    if law == 3:
        rate = rate + Wt_f
    return _matvec(Gamma_k, rate)


@jit
def kinematic_law_terms(z, V, Z, p_known, cmask, qp, pidx, sel, b_hat, f_tilde_f, K_v, pdot_o_d, w1,
                        f_task, f_d, p, has_p):
    """The terms both laws share: (Ĵ(q; b̂), f̃ = f - f^d, v = ṗ_o^d − K_v f̃_f (3.19), v + w1,
    p̂ = Z b̂ + p_known (3.11), ε = p − p̂ (3.14), zero without a measured p)."""
    J_hat = jacobian(z, V, cmask, b_hat, qp, pidx, sel)
    v = pdot_o_d - _matvec(K_v, f_tilde_f)
    p_hat = _matvec(Z, b_hat) + p_known
    eps = p - p_hat if has_p else np.zeros(p_hat.shape[0])
    return J_hat, f_task - f_d, v, v + w1, p_hat, eps


TORQUE_BLOCKS = ('qdot_r', 'qddot_r', 'sigma', 'eps', 'p_hat', 'f_tilde', 'v', 'b_dot', 'tau', 'a_dot', 'q_tilde',
                 'q_d_next', 'new_a', 'new_b', 'new_ff', 'F')


@jit
def torque_layout(n, m, l, n_a):
    """Sizes of the blocks of the torque law's work array, in the order of TORQUE_BLOCKS."""
    return (n, n, n, m, m, m, m, l, n, n_a, n, n, n_a, l, m, n * l)


@jit
def _block(buf, sizes, i):
    start = 0
    for k in range(i):
        start += sizes[k]
    return buf[start:start + sizes[i]]


@jit
def torque_cascade(buf, q, qdot, theta, rev_f, Cc, Cs, C0, R_base, p_base, col_frame, col_axis, pidx, l, sel,
                   cmask, b_hat, f_tilde_f, K_v, pdot_o_d, pddot_o_d, f_task, f_d, f3, p, damp_eye, law, Gamma_k,
                   gamma_eps, lambda_k, n_a):
    """The torque law up to the dynamic regressor (Table 3.2, cascade (3.47)), into the blocks of
    ``buf`` (torque_layout): the axes of :func:`kin_terms`; Ĵ, f̃, v, p̂, ε as :func:`kinematic_law_terms`;
    q̇_r = Ĵ†(v + w1) (3.47), σ = q̇ − q̇_r (3.38), F(q, f) (3.34), b̂̇ of (3.42) (or the law ``law``),
    and q̈_r = d/dt[Ĵᵀ A⁻¹](v + w1) + Ĵ† v̇ with A = Ĵ Ĵᵀ + μ² I, v̇ = p̈_o^d − K_v λ_k (f̃ − f̃_f),
    d/dt Ĵ = Ḋ(q, q̇) b̂ + D(q) b̂̇. Returns (status, relative det) of inverse_spd_small; with a
    status other than SINGULAR_NONE the blocks mean nothing."""
    n, m = q.shape[0], sel.shape[0]
    sizes = torque_layout(n, m, l, n_a)
    z, V, Z, p_known, Vdot, zdot = kin_terms(q, qdot, True, theta, rev_f, Cc, Cs, C0, R_base, p_base, col_frame,
                                             col_axis, pidx, l, sel)
    qp, qdp = np.empty(pidx.shape[0]), np.empty(pidx.shape[0])
    for i in range(pidx.shape[0]):
        qp[i], qdp[i] = q[pidx[i]], qdot[pidx[i]]
    J_hat, f_tilde, v, vw, p_hat, eps = kinematic_law_terms(z, V, Z, p_known, cmask, qp, pidx, sel, b_hat,
                                                            f_tilde_f, K_v, pdot_o_d, np.zeros(m), f_task, f_d,
                                                            p, True)
    A_inv, status, rel = inverse_spd_small(_gram(J_hat, damp_eye))
    y = _matvec(A_inv, vw)
    qdot_r = _matTvec(J_hat, y)                                       # (3.47)
    sigma = qdot - qdot_r                                             # (3.38)
    F = regressor_F(z, V, cmask, f3, l)                               # (3.34)
    Wt_f = _matTvec(regressor_W(Vdot, l, sel), f_tilde) if law == 3 else np.zeros(l)
    b_dot = adaptation_rate(law, Gamma_k, gamma_eps, Z, eps, -_matTvec(F, sigma), Wt_f)   # (3.42)
    v_dot = pddot_o_d - _matvec(K_v, lambda_k * (f_tilde - f_tilde_f))                  # (3.20)
    J_dot = (jacobian_derivative(z, V, zdot, Vdot, cmask, b_hat, qp, qdp, pidx, sel)
             + jacobian_from_parameters_only(z, V, cmask, b_dot, pidx.shape[0], sel))
    Jdy = _matTvec(J_dot, y)
    rhs = v_dot - _matvec(J_dot, qdot_r) - _matvec(J_hat, Jdy)
    qddot_r = Jdy + _matTvec(J_hat, _matvec(A_inv, rhs))
    _block(buf, sizes, 0)[:] = qdot_r
    _block(buf, sizes, 1)[:] = qddot_r
    _block(buf, sizes, 2)[:] = sigma
    _block(buf, sizes, 3)[:] = eps
    _block(buf, sizes, 4)[:] = p_hat
    _block(buf, sizes, 5)[:] = f_tilde
    _block(buf, sizes, 6)[:] = v
    _block(buf, sizes, 7)[:] = b_dot
    _block(buf, sizes, 15)[:] = F.ravel()
    return status, rel


@jit
def _all_finite(x):
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return False
    return True


@jit
def law_commit(b_hat, b_dot, dt, f_tilde_f, f_tilde, decay, Lambda_l):
    """(b̂ + dt b̂̇, the exact ZOH step of (3.20) e^{−λ_k dt} f̃_f + (1 − e^{−λ_k dt}) f̃,
    ½ f̃_fᵀ Λ_l f̃_f of (3.27)) of both laws, from the state before the step."""
    new_b = b_hat + dt * b_dot
    new_ff = decay * f_tilde_f + (1.0 - decay) * f_tilde
    return new_b, new_ff, 0.5 * _dot(_matTvec(Lambda_l, f_tilde_f), f_tilde_f)


@jit
def torque_finish(buf, Y, a_hat, b_hat, w2, K_d, Gamma_d, adapt, q, q_d, lambda_d, dt, f_tilde_f, Lambda_l,
                  decay):
    """After the regressor, on the blocks :func:`torque_cascade` wrote: τ = Y â − K_d σ + F b̂ + w2
    (3.40), â̇ = −Γ_d Yᵀ σ (3.43) (0 unless ``adapt``), q̃ = q − q_d, q_d ← q_d + dt (q̇_r + λ_d q̃)
    (3.49), â by forward Euler and :func:`law_commit`, into their blocks.
    Returns (every new value finite, filter storage)."""
    n, l, n_a = q.shape[0], b_hat.shape[0], a_hat.shape[0]
    sizes = torque_layout(n, f_tilde_f.shape[0], l, n_a)
    qdot_r, qddot_r, sigma = _block(buf, sizes, 0), _block(buf, sizes, 1), _block(buf, sizes, 2)
    eps, f_tilde, b_dot = _block(buf, sizes, 3), _block(buf, sizes, 5), _block(buf, sizes, 7)
    F = _block(buf, sizes, 15).reshape((n, l))
    tau = _matvec(Y, a_hat) - _matvec(K_d, sigma) + _matvec(F, b_hat) + w2
    a_dot = -_matvec(Gamma_d, _matTvec(Y, sigma)) if adapt else np.zeros(n_a)
    q_tilde = q - q_d
    q_d_next = q_d + dt * (qdot_r + lambda_d * q_tilde)
    new_a = a_hat + dt * a_dot
    new_b, new_ff, storage = law_commit(b_hat, b_dot, dt, f_tilde_f, f_tilde, decay, Lambda_l)
    _block(buf, sizes, 8)[:] = tau
    _block(buf, sizes, 9)[:] = a_dot
    _block(buf, sizes, 10)[:] = q_tilde
    _block(buf, sizes, 11)[:] = q_d_next
    _block(buf, sizes, 12)[:] = new_a
    _block(buf, sizes, 13)[:] = new_b
    _block(buf, sizes, 14)[:] = new_ff
    finite = (_all_finite(qdot_r) and _all_finite(eps) and _all_finite(new_b) and _all_finite(new_ff)
              and _all_finite(b_dot) and _all_finite(tau) and _all_finite(qddot_r) and _all_finite(new_a))
    return finite, storage


@jit
def contact_forces(d, g, carried):
    """f_i^d = f_g,i d_i − (1/n) Σ_j f_g,j d_j + carried_i  (3.21), (n, 3)."""
    n = d.shape[0]
    out = np.empty((n, 3))
    for a in range(3):
        s = 0.0
        for i in range(n):
            s += g[i] * d[i, a]
        mean = s / n
        for i in range(n):
            out[i, a] = (g[i] * d[i, a] - mean) + carried[i, a]
    return out


_warm = False


def warm() -> None:
    """Load (or compile) every kernel once, on tiny inputs of the types the controllers pass, so a
    process pays numba's start-up when it builds a controller and not inside its first tick."""
    global _warm
    if _warm:
        return
    f1, f2, f3, i1 = np.zeros(2), np.zeros((2, 3)), np.zeros((2, 3, 3)), np.zeros(0, dtype=np.int64)
    eye, sel, frame = np.eye(2), np.arange(2), np.arange(2)
    z, V, Z, pk, Vd, zd = kin_terms(f1, f1, True, f1, f1, f3, f3, f3, np.eye(3), np.zeros(3), frame, frame, i1, 2, sel)
    column_rates(f1, f2, f2, f1, frame, False)
    jacobian(f2, f2, eye, f1, np.zeros(0), i1, sel)
    jacobian_from_parameters_only(f2, f2, eye, f1, 0, sel)
    jacobian_derivative(f2, f2, f2, f2, eye, f1, np.zeros(0), np.zeros(0), i1, sel)
    regressor_W(f2, 2, sel)
    regressor_F(f2, f2, eye, np.zeros(3), 2)
    inverse_spd_small(eye)
    adaptation_rate(2, eye, 1.0, eye, f1, f1, f1)
    kinematic_law_terms(f2, f2, eye, f1, eye, np.zeros(0), i1, sel, f1, f1, eye, f1, f1, f1, f1, f1, True)
    buf = np.zeros(sum(torque_layout(2, 2, 2, 2)))
    torque_cascade(buf, f1, f1, f1, f1, f3, f3, f3, np.eye(3), np.zeros(3), frame, frame, i1, 2, sel, eye, f1, f1,
                   eye, f1, f1, f1, f1, np.zeros(3), f1, eye, 2, eye, 1.0, 1.0, 2)
    law_commit(f1, f1, 1.0, f1, f1, 0.5, eye)
    torque_finish(buf, eye, f1, f1, f1, eye, eye, True, f1, f1, 1.0, 1.0, f1, eye, 0.5)
    rotations(f1, f1, f1, f3, f3, f3, np.eye(3))
    contact_forces(f2, f1, f2)
    _warm = True
