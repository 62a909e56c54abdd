"""Cooperative task space of two arms (thesis 1.4.1, Chiacchio et al. 1996; quaternions as Caccavale et al. 2000).

Pose map, for the hands (p_1, Q_1), (p_2, Q_2) in the world frame:

    p_a = (p_1 + p_2)/2,   p_r = p_2 - p_1                                  (1.13a)
    Q_r = Q_1^{-1} * Q_2,  Q_a = Q_1 * Q_r^{1/2},  Q_r^{1/2} = Q(ϑ/2, r)      (1.14)  (R_a, R_r of (1.13b))

and back, desired hands from desired absolute/relative poses:

    p_1 = p_a - p_r/2,  p_2 = p_a + p_r/2                                    (1.15a)
    Q_1 = Q_a * Q(ϑ_r/2, -r),  Q_2 = Q_1 * Q_r                               (1.16)  (R_1, R_2 of (1.15b))

Q_r and -Q_r are the same relative rotation but their halves are not; Q_r is taken with Q_rs >= 0
(ϑ ∈ [0, π], the sign (C.10) chooses), so Q_a is halfway along the shorter rotation from hand 1 to
hand 2 and does not depend on the signs of Q_1, Q_2.  At ϑ = π the half is ambiguous (two opposite
halfway frames); the map is continuous everywhere else.

Velocities (twists [ṗ; ω], world frame, as the geometric Jacobians (D.2)):

    ṗ_a = (ṗ_1 + ṗ_2)/2,  ṗ_r = ṗ_2 - ṗ_1,  ω_r = ω_2 - ω_1                (1.19)
    ω_a = (ω_1 + ω_2)/2 - ½ w × (ω_2 - ω_1),  w = tan(ϑ/4) R_1 r             (exact ω of Q_a)

ω_r is the angular velocity of R_r expressed in the world frame (Ṙ_r = R_1ᵀ S(ω_2 - ω_1) R_2).  The
thesis's absolute Jacobian (1.19), J_a = [J_1/2, J_2/2], drops the w term: it is exact where the
relative rotation is zero (ϑ = 0, as in 4.2.1 after the hands' premultiplied orientations) and off by
O(ϑ |ω_2 - ω_1|) elsewhere.  :func:`cooperative_jacobian` gives (1.19) by default and the exact rows when
the hand quaternions are passed.

Virtual sticks (symmetric formulation, 4.1.2): a stick of length l fixed at a hand (p, Q) along the z axis of
Q_v = Q ∗ C (C its constant rotation in the hand) is r = l R_v z (4.10)-(4.11), its tip p_s = p + r (4.14), and
for a rigid stick the tip moves with [ṗ_s; ω] = [I −S(r); O I] [ṗ; ω] (ṗ_s = ṗ + ω × r).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import quaternion as qu

__all__ = ['CooperativePose', 'HandPoses', 'absolute_relative', 'hand_poses', 'absolute_rate_vector',
           'cooperative_jacobian', 'cooperative_error', 'hand_velocities', 'hand_pose', 'hand_jacobian', 'joint_space_jacobian',
           'VirtualStick', 'virtual_stick', 'stick_jacobian']


class CooperativePose(NamedTuple):
    p_a: np.ndarray
    Q_a: np.ndarray
    p_r: np.ndarray
    Q_r: np.ndarray


class VirtualStick(NamedTuple):
    p_s: np.ndarray    # the tip, p + r (4.14)
    r: np.ndarray      # the stick, l R_v z (4.10)
    u: np.ndarray      # its direction R_v z


class HandPoses(NamedTuple):
    p_1: np.ndarray
    Q_1: np.ndarray
    p_2: np.ndarray
    Q_2: np.ndarray


def _position(name: str, p) -> np.ndarray:
    return qu.finite_array(name, p, (3,))


# ---------------------------------------------------------------------------- poses
def absolute_relative(p_1, Q_1, p_2, Q_2) -> CooperativePose:
    """(p_a, Q_a, p_r, Q_r) of the hands (p_1, Q_1), (p_2, Q_2)  (1.13a), (1.14); Q_r with Q_rs >= 0."""
    p_1, p_2 = _position('p_1', p_1), _position('p_2', p_2)
    Q_1, Q_2 = qu.as_quaternion(Q_1, 'Q_1'), qu.as_quaternion(Q_2, 'Q_2')
    Q_r = qu.canonical(qu.normalise(qu.product(qu.conjugate(Q_1), Q_2)))
    Q_a = qu.product(Q_1, qu.power(Q_r, 0.5))
    return CooperativePose(0.5 * (p_1 + p_2), Q_a, p_2 - p_1, Q_r)


def hand_poses(p_a, Q_a, p_r, Q_r) -> HandPoses:
    """Hand poses (p_1, Q_1, p_2, Q_2) of an absolute/relative pose  (1.15a), (1.16); the exact inverse of
    :func:`absolute_relative` (Q_r is read with Q_rs >= 0, as that returns it)."""
    p_a, p_r = _position('p_a', p_a), _position('p_r', p_r)
    Q_a, Q_r = qu.as_quaternion(Q_a, 'Q_a'), qu.canonical(qu.as_quaternion(Q_r, 'Q_r'))
    Q_1 = qu.product(Q_a, qu.conjugate(qu.power(Q_r, 0.5)))    # Q(ϑ/2, r)^{-1} = Q(ϑ/2, -r)
    return HandPoses(p_a - 0.5 * p_r, Q_1, p_a + 0.5 * p_r, qu.product(Q_1, Q_r))


# ---------------------------------------------------------------------------- velocities
def absolute_rate_vector(Q_1, Q_2) -> np.ndarray:
    """w = tan(ϑ/4) R_1 r = vec(Q_w) / (1 + Q_ws), Q_w = Q_2 * Q_1^{-1} with Q_ws >= 0 (the relative rotation
    in world axes): the term by which ω_a differs from (ω_1 + ω_2)/2 (module docstring)."""
    Q_1, Q_2 = qu.as_quaternion(Q_1, 'Q_1'), qu.as_quaternion(Q_2, 'Q_2')
    Q_w = qu.canonical(qu.normalise(qu.product(Q_2, qu.conjugate(Q_1))))
    return Q_w[..., 1:] / (1.0 + Q_w[..., :1])


def _jacobian_pair(J_1, J_2):
    J_1, J_2 = qu.finite_array('J_1', J_1, ()), qu.finite_array('J_2', J_2, ())
    for name, J in (('J_1', J_1), ('J_2', J_2)):
        if J.ndim != 2 or J.shape[0] != 6:
            raise ValueError(f'{name}: expected a 6 x n geometric Jacobian [J_p; J_o], got shape {J.shape}')
    if J_1.shape != J_2.shape:
        raise ValueError(f'J_1 and J_2 must act on the same joint vector (place each arm\'s columns with '
                         f'joint_space_jacobian), got {J_1.shape} and {J_2.shape}')
    return J_1, J_2


def cooperative_jacobian(J_1, J_2, Q_1=None, Q_2=None) -> np.ndarray:
    """J = [J_a; J_r] (12 x n) of (1.18)-(1.19): [ṗ_a; ω_a; ṗ_r; ω_r] = J q̇.

    J_1, J_2 are the hands' geometric Jacobians (6 x n, rows [ṗ; ω], world frame) over one joint vector
    q of n entries: [J_1 0] and [0 J_2] for two separate arms (J_a = [J_1/2, J_2/2], J_r = [-J_1, J_2],
    (1.19)), or the two row blocks of J_M (D.3b) when the arms share the torso.  Without Q_1, Q_2 the
    absolute angular rows are (1.19)'s (ω_1 + ω_2)/2; with them, the exact angular velocity of Q_a."""
    J_1, J_2 = _jacobian_pair(J_1, J_2)
    J_a, J_r = 0.5 * (J_1 + J_2), J_2 - J_1
    if (Q_1 is None) != (Q_2 is None):
        raise ValueError('pass both hand quaternions Q_1, Q_2 (exact absolute rows) or neither ((1.19))')
    if Q_1 is not None:
        J_a[3:] -= 0.5 * qu.skew(absolute_rate_vector(Q_1, Q_2)) @ J_r[3:]
    return np.vstack([J_a, J_r])


def cooperative_error(x, x_d) -> np.ndarray:
    """x̃ = [p̃_a; Q̃_v,a; p̃_r; R_1 Q̃_v,r] (12,) of a cooperative pose x against a desired one x_d (both
    :class:`CooperativePose`), measured − desired as (4.13), (4.15): the error e of (1.17)-(1.18) in the rows
    of :func:`cooperative_jacobian`, so q̇ = J† (v^d − K x̃) drives it to zero (:mod:`cooperative_kinematic`).

    Q̃_a = Q_a ∗ (Q_a^d)⁻¹ as (4.15).  Q_r = Q_1⁻¹ ∗ Q_2 lives in hand 1's frame (Ṙ_r = S(R_1ᵀ ω_r) R_r with
    ω_r = ω_2 − ω_1 in the world frame), so its error Q̃_r = Q_r ∗ (Q_r^d)⁻¹ is turned into the world frame by
    R_1, hand 1's orientation at x; then ω_r = −K R_1 Q̃_v,r makes Q̃_v,r decay as ω_a = −K Q̃_v,a does Q̃_v,a."""
    x, x_d = CooperativePose(*x), CooperativePose(*x_d)
    p_a, p_r = _position('p_a', x.p_a), _position('p_r', x.p_r)
    Q_1 = hand_poses(*x).Q_1
    e_a = qu.error_vector(qu.as_quaternion(x.Q_a, 'Q_a'), qu.as_quaternion(x_d.Q_a, 'Q_a^d'))
    e_r = qu.error_vector(qu.as_quaternion(x.Q_r, 'Q_r'), qu.as_quaternion(x_d.Q_r, 'Q_r^d'))
    return np.concatenate([p_a - _position('p_a^d', x_d.p_a), e_a, p_r - _position('p_r^d', x_d.p_r),
                           qu.rotate(Q_1, e_r)], axis=-1)


def hand_velocities(v_a, v_r, Q_r_world=None):
    """Hand twists (v_1, v_2) of an absolute twist v_a = [ṗ_a; ω_a] and relative twist v_r = [ṗ_r; ω_r]
    (world frame), the velocity form of (1.15a)-(1.16) used for ṗ^d, ω^d in (4.28): ṗ_1 = ṗ_a - ṗ_r/2,
    ṗ_2 = ṗ_a + ṗ_r/2, ω_{1,2} = ω_a ∓ ω_r/2 (the inverse of (1.19)).  With ``Q_r_world`` (the relative
    rotation in world axes, Q_2 * Q_1^{-1}) the inverse of the exact rows: ω_{1,2} = ω_a + ½ w × ω_r ∓ ω_r/2."""
    v_a, v_r = qu.finite_array('v_a', v_a, (6,)), qu.finite_array('v_r', v_r, (6,))
    w_a = v_a[..., 3:].copy()
    if Q_r_world is not None:
        Q_w = qu.canonical(qu.as_quaternion(Q_r_world, 'Q_r_world'))
        w_a = w_a + 0.5 * np.cross(Q_w[..., 1:] / (1.0 + Q_w[..., :1]), v_r[..., 3:])
    v_1 = np.concatenate([v_a[..., :3] - 0.5 * v_r[..., :3], w_a - 0.5 * v_r[..., 3:]], axis=-1)
    v_2 = np.concatenate([v_a[..., :3] + 0.5 * v_r[..., :3], w_a + 0.5 * v_r[..., 3:]], axis=-1)
    return v_1, v_2


# ---------------------------------------------------------------------------- arms
def hand_pose(T):
    """(p, Q) of a world <- hand homogeneous transform (4 x 4), Q by (C.10) with Q_s >= 0."""
    T = qu.finite_array('T', T, (4, 4))
    return T[..., :3, 3].copy(), qu.from_matrix(T[..., :3, :3])


def hand_jacobian(arm, q, frames=None) -> np.ndarray:
    """Geometric Jacobian J = [J_p; J_o] (6 x n, world frame) of an ArmDescription's end-effector  (D.2):
    column i is [z_{i-1} × (p_n - o_{i-1}); z_{i-1}] for a revolute joint, [z_{i-1}; 0] for a prismatic one.
    ``frames``: ``arm.frame_transforms(q)`` when the caller has it already (then q is not used)."""
    F = arm.frame_transforms(q) if frames is None else frames
    z, o, p = F[:-1, :3, 2], F[:-1, :3, 3], F[-1, :3, 3]
    revolute = np.array([j.kind == 'revolute' for j in arm.joints])[:, None]
    J_p = np.where(revolute, np.cross(z, p - o), z)
    J_o = np.where(revolute, z, 0.0)
    return np.vstack([J_p.T, J_o.T])


def joint_space_jacobian(J_arm, columns, n: int) -> np.ndarray:
    """One hand's 6 x n Jacobian over the whole joint vector: column k of ``J_arm`` goes to ``columns[k]``,
    the others are zero.  For the DIA10 (D.3a)-(D.3b) the right arm's columns are 0..7 and the left arm's
    0, 8..14 (the torso q_1 is in both), so [joint_space_jacobian(J_R, ...); joint_space_jacobian(J_L, ...)]
    is J_M; for two separate arms with n_1, n_2 joints they are 0..n_1-1 and n_1..n_1+n_2-1."""
    J_arm = qu.finite_array('J_arm', J_arm, ())
    cols = np.asarray(columns, dtype=int).reshape(-1)
    if J_arm.ndim != 2 or J_arm.shape[0] != 6 or cols.shape != (J_arm.shape[1],):
        raise ValueError(f'J_arm: expected 6 x {cols.size} (one column per entry of columns), got {J_arm.shape}')
    if len(set(cols.tolist())) != len(cols) or cols.min(initial=0) < 0 or cols.max(initial=-1) >= n:
        raise ValueError(f'columns: distinct indices in [0, {n}), got {cols.tolist()}')
    J = np.zeros((6, n))
    J[:, cols] = J_arm
    return J


# ---------------------------------------------------------------------------- virtual sticks (4.10)-(4.14)
def virtual_stick(p, Q, C, length) -> VirtualStick:
    """(p_s, r, u) of a stick of ``length`` l (m, >= 0) at the hand (p, Q): u = R(Q ∗ C) z, r = l u  (4.10)-(4.11),
    p_s = p + r  (4.14); C is the stick's constant rotation in the hand (Q(±π/2, x) in (4.11))."""
    p, C = _position('p', p), qu.as_quaternion(C, 'C')
    length = qu.finite_array('length', length, ())
    if np.any(length < 0.0):
        raise ValueError(f'length: a stick length must be >= 0, got {length!r}')
    u = qu.rotate(qu.product(qu.as_quaternion(Q, 'Q'), C), np.array([0.0, 0.0, 1.0]))
    r = length[..., None] * u
    return VirtualStick(p + r, r, u)


def stick_jacobian(J, r) -> np.ndarray:
    """J_s = [I −S(r); O I] J (6 x n): [ṗ_s; ω] = J_s q̇ of the tip of a rigid stick r (world frame) at a hand
    with the geometric Jacobian J = [J_p; J_o]; ṗ_s = ṗ + ω × r, the map that
    :func:`cooperative_kinematic.virtual_stick_twist` inverts (4.17)."""
    J = qu.finite_array('J', J, ())
    if J.ndim != 2 or J.shape[0] != 6:
        raise ValueError(f'J: expected a 6 x n geometric Jacobian [J_p; J_o], got shape {J.shape}')
    r = _position('r', r)
    return np.vstack([J[:3] - qu.skew(r) @ J[3:], J[3:]])
