"""Unit quaternion algebra of the thesis's appendix C, vectorised over leading axes.

Convention (thesis (C.4)): Q = [Q_s, Q_v^T]^T, scalar first, Q = {cos(θ/2), sin(θ/2) r} for a
rotation by θ about the unit axis r.  Every function takes arrays of shape (..., 4) (and
(..., 3) vectors, (..., 3, 3) matrices) and broadcasts over the leading axes.

Input checks (ValueError naming the argument): a wrong last dimension, a non-finite entry, and,
wherever a quaternion stands for a rotation, a norm farther than ``UNIT_TOL`` from 1 (C.5).
Nothing is silently normalised: :func:`normalise` is the one explicit way to project onto (C.5).
:func:`product` and :func:`conjugate` accept any finite quaternion (the algebra is defined on
all of them, and :func:`derivative` multiplies by the pure quaternion [0, ω]).

Sign: Q and -Q are the same rotation.  Where a unique quaternion is needed the one with
Q_s >= 0 is returned, the choice (C.10) makes ("θ ∈ [-π, π], any rotation can be described").
"""

from __future__ import annotations

import numpy as np

__all__ = ['UNIT_TOL', 'IDENTITY', 'finite_array', 'as_quaternion', 'product', 'conjugate', 'norm', 'normalise',
           'canonical', 'from_axis_angle', 'to_axis_angle', 'power', 'to_matrix', 'from_matrix', 'rotate', 'error_vector',
           'derivative', 'skew']

UNIT_TOL = 1e-6
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


# ---------------------------------------------------------------------------- checks
def finite_array(name: str, value, last: tuple) -> np.ndarray:
    """``value`` as a float array whose shape ends in ``last``, every entry finite; else ValueError."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name}: expected an array of numbers, got {value!r}') from None
    if a.ndim < len(last) or a.shape[a.ndim - len(last):] != last:
        raise ValueError(f'{name}: expected shape (..., {", ".join(map(str, last))}), got {np.shape(value)}')
    if not np.all(np.isfinite(a)):
        raise ValueError(f'{name}: every entry must be finite')
    return a


def as_quaternion(Q, name: str = 'Q', unit: bool = True) -> np.ndarray:
    """``Q`` as a float array (..., 4); with ``unit`` its norm must be 1 within UNIT_TOL (C.5)."""
    a = finite_array(name, Q, (4,))
    if unit:
        err = np.abs(np.linalg.norm(a, axis=-1) - 1.0)
        if np.any(err > UNIT_TOL):
            raise ValueError(f'{name}: a rotation needs a unit quaternion (C.5), |Q| - 1 = {float(np.max(err)):.3g}')
    return a


def _vector(name: str, v) -> np.ndarray:
    return finite_array(name, v, (3,))


def skew(v) -> np.ndarray:
    """S(v) (..., 3, 3), the vectorial product operator of (C.7): S(v) w = v × w."""
    v = _vector('v', v)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return S


# ---------------------------------------------------------------------------- algebra
def product(Q1, Q2) -> np.ndarray:
    """Q1 * Q2 = {Q_s1 Q_s2 - Q_v1ᵀ Q_v2, Q_s1 Q_v2 + Q_s2 Q_v1 + Q_v1 × Q_v2}  (C.6): the quaternion of R1 R2."""
    a, b = as_quaternion(Q1, 'Q1', unit=False), as_quaternion(Q2, 'Q2', unit=False)
    s1, v1, s2, v2 = a[..., :1], a[..., 1:], b[..., :1], b[..., 1:]
    s = s1 * s2 - np.sum(v1 * v2, axis=-1, keepdims=True)
    return np.concatenate([s, s1 * v2 + s2 * v1 + np.cross(v1, v2)], axis=-1)


def conjugate(Q) -> np.ndarray:
    """{Q_s, -Q_v}: for a unit Q this is Q^{-1}, the quaternion of R^T (appendix C.2)."""
    a = as_quaternion(Q, unit=False)
    return np.concatenate([a[..., :1], -a[..., 1:]], axis=-1)


def norm(Q) -> np.ndarray:
    """sqrt(Q_s² + Q_vᵀ Q_v), 1 for a rotation (C.5)."""
    return np.linalg.norm(as_quaternion(Q, unit=False), axis=-1)


def normalise(Q) -> np.ndarray:
    """Q / |Q|, the projection onto (C.5); ValueError for a (numerically) zero quaternion."""
    a = as_quaternion(Q, unit=False)
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError('Q: a zero quaternion has no direction to normalise to')
    return a / n


def canonical(Q) -> np.ndarray:
    """The representative with Q_s >= 0 of the rotation Q (the sign (C.10) assumes)."""
    a = as_quaternion(Q)
    return np.where(a[..., :1] < 0.0, -a, a)


# ---------------------------------------------------------------------------- axis-angle
def from_axis_angle(r, theta) -> np.ndarray:
    """Q(θ, r) = {cos(θ/2), sin(θ/2) r}  (C.4); r must be a unit vector (appendix C)."""
    r = _vector('r', r)
    err = np.abs(np.linalg.norm(r, axis=-1) - 1.0)
    if np.any(err > UNIT_TOL):
        raise ValueError(f'r: the rotation axis must be a unit vector, |r| - 1 = {float(np.max(err)):.3g}')
    th = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(th)):
        raise ValueError('theta: must be finite')
    lead = np.broadcast_shapes(th.shape, r.shape[:-1])
    h = th[..., None] / 2.0
    return np.concatenate([np.broadcast_to(np.cos(h), lead + (1,)), np.broadcast_to(np.sin(h) * r, lead + (3,))], axis=-1)


def to_axis_angle(Q):
    """(r, θ) with Q = Q(θ, r), θ = 2 atan2(|Q_v|, Q_s) ∈ [0, 2π] (C.4); r = e_x where θ = 0
    (the axis is arbitrary there, (C.3))."""
    a = as_quaternion(Q)
    s = np.linalg.norm(a[..., 1:], axis=-1)
    theta = 2.0 * np.arctan2(s, a[..., 0])
    safe = np.where(s > 0.0, s, 1.0)[..., None]
    r = np.where(s[..., None] > 0.0, a[..., 1:] / safe, np.array([1.0, 0.0, 0.0]))
    return r, theta


def power(Q, t) -> np.ndarray:
    """Q^t = Q(t θ, r) = exp{t log Q}, as Q_r^{1/2} = Q(ϑ/2, r) in (1.14); θ, r from :func:`to_axis_angle`
    of Q as given (pass :func:`canonical` (Q) for the rotation through the shorter way)."""
    r, theta = to_axis_angle(Q)
    return from_axis_angle(r, np.asarray(t, dtype=float) * theta)


# ---------------------------------------------------------------------------- rotation matrices
def to_matrix(Q) -> np.ndarray:
    """R(Q_s, Q_v) = (Q_s² - Q_vᵀQ_v) I + 2 Q_v Q_vᵀ + 2 Q_s S(Q_v), the matrix (C.8).  The printed (C.7),
    (2Q_s² - Q_vᵀQ_v) I + 2(Q_v Q_vᵀ - Q_s S(Q_v)), disagrees with (C.8) in the sign of the S term and
    the diagonal; (C.8) is the one that the product (C.6) composes (R(Q1 * Q2) = R(Q1) R(Q2))."""
    a = as_quaternion(Q)
    s, v = a[..., 0], a[..., 1:]
    R = (s * s - np.sum(v * v, axis=-1))[..., None, None] * np.eye(3)
    return R + 2.0 * v[..., :, None] * v[..., None, :] + 2.0 * s[..., None, None] * skew(v)


def from_matrix(R, tol: float = UNIT_TOL) -> np.ndarray:
    """The unit quaternion with Q_s >= 0 of a rotation matrix  (C.9)-(C.10).

    (C.10) takes each |component| from a square root of the diagonal and its sign from an
    off-diagonal difference, which loses the sign where that difference vanishes (at θ = π).
    Shepperd's method gives the same quaternion for every rotation, 180° included: the largest of
    4Q_s², 4Q_vx², 4Q_vy², 4Q_vz² (1 + tr R, 1 + 2 r_ii - tr R) is taken from its square root and
    the other three from the off-diagonal sums/differences divided by it.  ``R`` must be orthonormal
    with det +1 within ``tol``."""
    R = finite_array('R', R, (3, 3))
    eye = np.broadcast_to(np.eye(3), R.shape)
    if np.any(np.abs(np.swapaxes(R, -1, -2) @ R - eye) > tol) or np.any(np.linalg.det(R) < 0.0):
        raise ValueError('R: not a rotation matrix (RᵀR = I and det R = +1 within tolerance)')
    tr = np.trace(R, axis1=-2, axis2=-1)
    d = np.stack([1.0 + tr, 1.0 + 2.0 * R[..., 0, 0] - tr, 1.0 + 2.0 * R[..., 1, 1] - tr,
                  1.0 + 2.0 * R[..., 2, 2] - tr], axis=-1)                   # 4Q_s², 4Q_vx², 4Q_vy², 4Q_vz²
    k = np.argmax(d, axis=-1)
    w = 0.5 * np.sqrt(np.take_along_axis(d, k[..., None], axis=-1)[..., 0])  # the largest |component|
    a32, a13, a21 = R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]
    s12, s13, s23 = R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1]
    f = 0.25 / w
    rows = [np.stack([w, a32 * f, a13 * f, a21 * f], axis=-1),                # 4 Q_s Q_v = (r32-r23, ...)
            np.stack([a32 * f, w, s12 * f, s13 * f], axis=-1),
            np.stack([a13 * f, s12 * f, w, s23 * f], axis=-1),
            np.stack([a21 * f, s13 * f, s23 * f, w], axis=-1)]
    Q = np.choose(k[..., None], rows)
    return np.where(Q[..., :1] < 0.0, -Q, Q) / np.linalg.norm(Q, axis=-1, keepdims=True)


def rotate(Q, v) -> np.ndarray:
    """R(Q) v of (C.8) without forming R: v + 2 Q_s Q_v × v + 2 Q_v × (Q_v × v)."""
    a, v = as_quaternion(Q), _vector('v', v)
    s, u = a[..., :1], a[..., 1:]
    c = np.cross(u, v)
    return v + 2.0 * s * c + 2.0 * np.cross(u, c)


# ---------------------------------------------------------------------------- control
def error_vector(Q, Qd) -> np.ndarray:
    """Q̃_v, the vector part of Q̃ = Q * (Q^d)^{-1}  (4.15), taken with Q̃_s >= 0: the 'vectorial part of
    the quaternion of R R^dT' of (4.28), whose quaternion (C.10) has Q_s >= 0.  It is sin(θ̃/2) r̃ of the
    world-frame error rotation, so ω = -K_o Q̃_v drives it to zero the shorter way round."""
    e = product(as_quaternion(Q, 'Q'), conjugate(as_quaternion(Qd, 'Qd')))
    return np.where(e[..., :1] < 0.0, -e[..., 1:], e[..., 1:])


def derivative(Q, omega) -> np.ndarray:
    """Q̇ = ½ [0, ω] * Q for the angular velocity ω in the world frame (the ω of the geometric
    Jacobians (D.2)); the body-frame form is ½ Q * [0, ω_body]."""
    a, w = as_quaternion(Q), _vector('omega', omega)
    return 0.5 * product(np.concatenate([np.zeros(w.shape[:-1] + (1,)), w], axis=-1), a)
