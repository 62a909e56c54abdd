"""Kinematic cooperative control laws of the thesis (4.1.1, 4.1.2, 4.2.1): joint velocities from task errors.

Every law is first order in the task space: a Cartesian command v is the desired velocity minus a gain
times the pose error, and the joint velocity is v mapped through the inverse of the Jacobian,

    q̇ = J⁻¹ v,  v = ẋ^d − K x̃                                          (4.6)-(4.7), (4.28)-(4.29)

With a square, non-singular J and an exact integration of q̇ the task error obeys x̃˙ = −K x̃, so it decays as
e^{−Kt}.  For a J that is not square (the 15-joint DIA10 J_M of (D.3b) against 12 task rows, (4.16)) or near a
singularity, :func:`damped_pseudo_inverse` gives J† = Jᵀ (J Jᵀ + μ² I)⁻¹, the damped least-squares inverse
(it minimises |J q̇ − v|² + μ² |q̇|²); μ is the caller's parameter (m, rad: the same units as J's rows) and μ = 0
is the plain Moore-Penrose inverse of a full-row-rank J (J⁻¹ when J is square).

Orientation: in the plane (4.1.1) the orientation is one angle and its error is the wrapped difference;
in 3-D the error is the vector part Q̃_v of Q̃ = Q ∗ (Q^d)⁻¹ (4.15), (4.28) (:func:`quaternion.error_vector`).

Signs.  The pose errors are measured − desired, x̃ = x − x^d ((4.13), (4.15)), so the feedback enters with a
minus sign: v = ẋ^d − K x̃ ((4.7), (4.28)).  The virtual-stick law (4.17) is printed with + K_p p̃_s and
+ K_o Q̃_v, which drives the error away (x̃˙ = +K x̃); :func:`virtual_stick_twist` uses − K_p p̃_s and
− K_o Q̃_v as (4.7) and (4.28) do.  (4.17) also prints the stick transformation as [I O; S(r) I], which would
add S(r) ṗ (m/s) to an angular velocity; the hand twist of a tip twist is ṗ = ṗ_s − ω × r = ṗ_s + S(r) ω,
ω unchanged, i.e. [I S(r); O I], which is what is used.

ROS-free: numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from . import cooperative, quaternion as qu

__all__ = ['damped_pseudo_inverse', 'joint_velocity', 'task_command', 'wrap_angle', 'planar_pose_error',
           'planar_absolute_relative', 'planar_hand_poses', 'twist_command', 'virtual_stick_twist']


# ---------------------------------------------------------------------------- inverse of J
def damped_pseudo_inverse(J, mu: float = 0.0) -> np.ndarray:
    """J† = Jᵀ (J Jᵀ + μ² I)⁻¹ (n x m) of an m x n Jacobian with m <= n; μ >= 0 the damping (row units of J):
    the checked input of :func:`cooperative.damped_pseudo_inverse` (3.16).

    μ = 0 is the Moore-Penrose inverse of a full-row-rank J (J⁻¹ for a square J); a rank-deficient J with
    μ = 0 is a ValueError (no joint velocity realises every v there: pass μ > 0)."""
    J = qu.finite_array('J', J, ())
    if J.ndim != 2 or J.shape[0] > J.shape[1] or J.shape[0] == 0:
        raise ValueError(f'J: expected an m x n Jacobian with 0 < m <= n, got shape {J.shape}')
    mu = float(mu)
    if not math.isfinite(mu) or mu < 0.0:
        raise ValueError(f'mu: the damping must be finite and >= 0, got {mu!r}')
    try:
        return cooperative.damped_pseudo_inverse(J, mu)          # (3.16), the slave controllers' inverse
    except ValueError as exc:
        raise ValueError(f'J: singular (rank-deficient) Jacobian; a damped inverse needs mu > 0 ({exc})') from None


def joint_velocity(J, v, mu: float = 0.0) -> np.ndarray:
    """q̇ = J† v  (4.6), (4.16), (4.29): J = diag{J_R, J_L} (4.6), or J_M (D.3b); see :func:`damped_pseudo_inverse`."""
    J = qu.finite_array('J', J, ())
    v = qu.finite_array('v', v, ())
    if v.shape != J.shape[:1]:
        raise ValueError(f'v: expected {J.shape[0]} entries (one per row of J), got shape {v.shape}')
    return damped_pseudo_inverse(J, mu) @ v


def task_command(xdot_d, x_err, K) -> np.ndarray:
    """v = ẋ^d − K x̃  (4.7), x̃ = x − x^d; K a scalar gain or one gain per task coordinate (the thesis's K ∈ R³)."""
    xdot_d = qu.finite_array('xdot_d', xdot_d, ())
    x_err = qu.finite_array('x_err', x_err, ())
    K = qu.finite_array('K', K, ())
    if xdot_d.shape != x_err.shape or xdot_d.ndim != 1:
        raise ValueError(f'xdot_d and x_err: expected two vectors of one length, got {xdot_d.shape}, {x_err.shape}')
    if K.shape not in ((), xdot_d.shape) or np.any(K < 0.0):
        raise ValueError(f'K: expected a gain >= 0, scalar or one per coordinate ({xdot_d.shape}), got {K!r}')
    return xdot_d - K * x_err


# ---------------------------------------------------------------------------- planar poses (4.1.1)
def wrap_angle(a):
    """a mapped into [−π, π): the planar orientation error of two angles that describe the same rotation."""
    return np.mod(np.asarray(a, dtype=float) + math.pi, 2.0 * math.pi) - math.pi


def planar_pose_error(x, x_d) -> np.ndarray:
    """x̃ = x − x^d of planar poses [p_x, p_y, φ] (4.5), the angle wrapped into [−π, π)."""
    x, x_d = qu.finite_array('x', x, (3,)), qu.finite_array('x_d', x_d, (3,))
    e = x - x_d
    e[..., 2] = wrap_angle(e[..., 2])
    return e


def planar_absolute_relative(x_1, x_2):
    """(x_a, x_r) of the planar hand poses x_i = [p_i; φ_i]: p_a = (p_1 + p_2)/2, p_r = p_2 − p_1 (1.13a);
    in the plane the rotations commute, so (1.14) is φ_a = (φ_1 + φ_2)/2, φ_r = φ_2 − φ_1.  Linear: it maps
    hand errors and velocities to absolute/relative ones the same way."""
    x_1, x_2 = qu.finite_array('x_1', x_1, (3,)), qu.finite_array('x_2', x_2, (3,))
    return 0.5 * (x_1 + x_2), x_2 - x_1


def planar_hand_poses(x_a, x_r):
    """(x_1, x_2) of planar absolute/relative poses: p_{1,2} = p_a ∓ p_r/2 (1.15a), φ_{1,2} = φ_a ∓ φ_r/2
    (the planar (1.16)); the inverse of :func:`planar_absolute_relative`."""
    x_a, x_r = qu.finite_array('x_a', x_a, (3,)), qu.finite_array('x_r', x_r, (3,))
    return x_a - 0.5 * x_r, x_a + 0.5 * x_r


# ---------------------------------------------------------------------------- 3-D twists (4.17), (4.28)
def _gain(name: str, K) -> np.ndarray:
    K = qu.finite_array(name, K, ())
    if K.shape not in ((), (3,)) or np.any(K < 0.0):
        raise ValueError(f'{name}: expected a gain >= 0, scalar or three entries, got {K!r}')
    return K


def twist_command(pdot_d, omega_d, p_err, Q_err_v, K_p, K_o) -> np.ndarray:
    """v = [ṗ^d − K_p p̃; ω^d − K_o Q̃_v]  (4.28): p̃ = p − p^d, Q̃_v of Q̃ = Q ∗ (Q^d)⁻¹ (4.15)."""
    pdot_d, omega_d = qu.finite_array('pdot_d', pdot_d, (3,)), qu.finite_array('omega_d', omega_d, (3,))
    p_err, Q_err_v = qu.finite_array('p_err', p_err, (3,)), qu.finite_array('Q_err_v', Q_err_v, (3,))
    return np.concatenate([pdot_d - _gain('K_p', K_p) * p_err, omega_d - _gain('K_o', K_o) * Q_err_v], axis=-1)


def virtual_stick_twist(pdot_s_d, omega_d, p_s_err, Q_err_v, r, K_p, K_o) -> np.ndarray:
    """Hand twist that moves the tip of a virtual stick r (p_s = p + r, (4.13)-(4.14)) by the command (4.28):
    ω = ω^d − K_o Q̃_v and ṗ = ṗ_s + S(r) ω with ṗ_s = ṗ_s^d − K_p p̃_s  (4.17 with the signs of the module
    docstring: − K, and [I S(r); O I])."""
    v_s = twist_command(pdot_s_d, omega_d, p_s_err, Q_err_v, K_p, K_o)
    r = qu.finite_array('r', r, (3,))
    return np.concatenate([v_s[..., :3] - np.cross(v_s[..., 3:], r), v_s[..., 3:]], axis=-1)
