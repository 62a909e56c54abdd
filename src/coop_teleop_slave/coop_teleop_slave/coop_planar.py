"""The planar cooperative experiment of thesis 4.1.1 as a kinematic simulation: (4.1)-(4.7) on the DIA10.

Arms (4.1).  The DIA10 (Table D.1) with every joint at zero except q3, q5, q7 (right chain) and q10, q12,
q14 (left chain): at that pose the axes of those six joints are vertical and the links between them
horizontal, so each arm is a planar 3R arm in the horizontal plane z = 1.337 m through the shoulders
(right shoulder at y = +0.38 m, left at y = −0.38 m; links 0.39, 0.33, 0.21 m).  Planar pose of a hand:
x = [p_x, p_y, φ] in the world frame at the Motoman's base (the thesis's E_s), with φ = (angle of the approach
axis z_8 in the plane) − π/2, so that φ_r = φ_2 − φ_1 = π (4.2b) with the hands facing each other along
p_r.  The 3 x 3 Jacobian of each arm is rows (ẋ, ẏ, ω_z) of the DIA10 geometric Jacobian (D.2) on its three
joints; J_p = diag{J_R, J_L} (4.6).

Reference (4.2)-(4.4): p_a^d = r_c [cos ωt, sin ωt] + p_a°, φ_a^d = (π/8) sin ωt + φ_a°, ω = π/8 rad/s,
p_r^d = l_c [cos φ_a, sin φ_a], φ_r^d = π, r_c = 0.1 m, l_c = 0.25 m, p_a° = (0, 0.4) m, φ_a° = π/2.
The φ_a in p_r^d is read as the desired φ_a^d (the reference must not depend on the state).  The hands'
desired poses and velocities follow from (1.15a) and its time derivative.

Which arm is hand 1.  (4.3) puts both hands on the right side of the robot (y = 0.275 and 0.525 m at
t = 0).  The right arm can reach either pose, the left arm only the nearer one: with hand 1 = right, hand 2
(at y = 0.525 m facing −y, wrist point at y = 0.735 m) is 1.12 m from the left shoulder, beyond the 0.72 m
the two first links reach.  So hand 1 is the left arm and hand 2 the right arm.  The initial joints solve
the hand poses at t = 0 exactly (the thesis's zero initial pose error), on the branch with both elbows in
front of the shoulder line (x > 0).  The simulation is kinematic, as the thesis's: no dynamics, no
collision checking (the left arm reaches across the torso's front).

Integration: explicit Euler, q_{k+1} = q_k + h q̇_k with q̇_k = J_p⁻¹(q_k) v(t_k, q_k) (4.6)-(4.7).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from coop_teleop_description import load_tree, manipulability

from . import cooperative_kinematic as ck
from . import cooperative_space as cs
from . import quaternion as qu

__all__ = ['R_C', 'L_C', 'OMEGA', 'P_A_O', 'PHI_A_O', 'PHI_R', 'HANDS', 'ACTIVE', 'PlanarArm', 'PlanarReference',
           'reference', 'planar_arms', 'initial_joints', 'PlanarRun', 'run', 'metrics', 'metrics_text']

R_C, L_C, OMEGA = 0.1, 0.25, math.pi / 8         # (4.2): radius, hand distance, π/8 rad/s
P_A_O, PHI_A_O, PHI_R = (0.0, 0.4), math.pi / 2, math.pi     # (4.3), (4.2b)
HANDS = ('left', 'right')                         # hand 1, hand 2 (module docstring)
ACTIVE = {'right': (3, 5, 7), 'left': (10, 12, 14)}          # (4.1), thesis joint numbers
ELBOW_FRONT_SEEDS = {'left': (2.1, -1.8, 0.8), 'right': (1.2, 2.1, 2.2)}


class PlanarArm:
    """One DIA10 chain with only three joints free: its planar pose x = [p_x, p_y, φ] and 3 x 3 Jacobian."""

    def __init__(self, tree, branch: str):
        self.branch = branch
        self.chain = tree.chain(branch)
        names = [f'joint_{k}' for k in ACTIVE[branch]]
        self.columns = [self.chain.joint_names.index(n) for n in names]
        J = cs.hand_jacobian(self.chain, self._full(np.zeros(3)))[:, self.columns]
        if np.abs(J[[2, 3, 4]]).max() > 1e-12:       # no ż, ω_x, ω_y: the arm moves in the plane
            raise ValueError(f'{branch}: joints {names} do not form a horizontal planar arm at the fixed pose')

    def _full(self, q3) -> np.ndarray:
        q = np.zeros(self.chain.n)
        q[self.columns] = q3
        return q

    def pose_jacobian(self, q3):
        """(x, J): the planar pose [p_x, p_y, φ] and rows (ẋ, ẏ, φ̇ = ω_z) of the geometric Jacobian (D.2)
        on the three free joints."""
        q = self._full(q3)
        F = self.chain.frame_transforms(q)
        x = np.array([F[-1, 0, 3], F[-1, 1, 3], ck.wrap_angle(math.atan2(F[-1, 1, 2], F[-1, 0, 2]) - math.pi / 2)])
        return x, cs.hand_jacobian(self.chain, q, frames=F)[np.ix_([0, 1, 5], self.columns)]


class PlanarReference(NamedTuple):
    x_a: np.ndarray
    x_r: np.ndarray
    xdot_a: np.ndarray
    xdot_r: np.ndarray


def reference(t, p_a_o=P_A_O, phi_a_o=PHI_A_O) -> PlanarReference:
    """x_a^d, x_r^d (4.2)-(4.4) and their time derivatives at time t (s)."""
    s, c = math.sin(OMEGA * t), math.cos(OMEGA * t)
    phi_a = math.pi / 8 * s + phi_a_o
    phidot_a = math.pi / 8 * OMEGA * c
    ca, sa = math.cos(phi_a), math.sin(phi_a)
    return PlanarReference(np.array([R_C * c + p_a_o[0], R_C * s + p_a_o[1], phi_a]),
                           np.array([L_C * ca, L_C * sa, PHI_R]),
                           np.array([-R_C * OMEGA * s, R_C * OMEGA * c, phidot_a]),
                           np.array([-L_C * sa * phidot_a, L_C * ca * phidot_a, 0.0]))


def planar_arms(tree=None) -> tuple:
    """(hand 1, hand 2) as PlanarArms of the DIA10 tree."""
    tree = tree if tree is not None else load_tree('motoman_dia10')
    return tuple(PlanarArm(tree, b) for b in HANDS)


def initial_joints(arm: PlanarArm, x_d, seed=None, iterations: int = 100) -> np.ndarray:
    """Joints with pose x_d, by Newton steps from ``seed`` (default: the elbow-in-front seed of the arm)."""
    q = np.array(ELBOW_FRONT_SEEDS[arm.branch] if seed is None else seed, dtype=float)
    for _ in range(iterations):
        x, J = arm.pose_jacobian(q)
        e = ck.planar_pose_error(x, x_d)
        if np.abs(e).max() < 1e-13:
            return q
        q = q - np.linalg.solve(J, e)
    raise ValueError(f'{arm.branch}: no joint solution for the planar pose {x_d} (out of reach?)')


class PlanarRun(NamedTuple):
    t: np.ndarray          # (N,) s
    q: np.ndarray          # (N, 6) [hand-1 arm, hand-2 arm] joints, rad
    qdot: np.ndarray       # (N, 6) rad/s, the command applied over [t_k, t_k + h)
    e_a: np.ndarray        # (N, 3) absolute pose error x_a − x_a^d [m, m, rad]
    e_r: np.ndarray        # (N, 3) relative pose error x_r − x_r^d
    e_hands: np.ndarray    # (N, 2, 3) hand pose errors x̃_1, x̃_2 (4.7)
    manipulability: np.ndarray  # (N, 2) sqrt(det(J_pos J_posᵀ)) of each arm's (ẋ, ẏ) rows


def run(h: float, duration: float = 40.0, K: float = 1.0, mu: float = 0.0, arms=None, q0=None) -> PlanarRun:
    """The 4.1.1 experiment at integration step h (s) for ``duration`` s with gain K and damping μ of the
    inverse (μ = 0: J_p⁻¹ as (4.6)).  q0 (6,) overrides the initial joints (default: zero pose error)."""
    if not (h > 0.0 and math.isfinite(h)) or not (duration > 0.0 and math.isfinite(duration)):
        raise ValueError(f'h and duration must be finite and > 0, got {h!r}, {duration!r}')
    arms = arms if arms is not None else planar_arms()
    n = int(round(duration / h)) + 1
    t = np.arange(n) * h
    if q0 is None:
        hands_d = ck.planar_hand_poses(*reference(0.0)[:2])
        q0 = np.concatenate([initial_joints(a, x) for a, x in zip(arms, hands_d)])
    q = qu.finite_array('q0', q0, (6,))
    if q.shape != (6,):
        raise ValueError(f'q0: expected the 6 joints [hand-1 arm, hand-2 arm], got shape {q.shape}')
    q = q.copy()
    out = {k: [] for k in PlanarRun._fields if k != 't'}
    for tk in t:
        ref = reference(tk)
        x_d = ck.planar_hand_poses(ref.x_a, ref.x_r)
        xdot_d = ck.planar_hand_poses(ref.xdot_a, ref.xdot_r)
        (x_1, J_1), (x_2, J_2) = arms[0].pose_jacobian(q[:3]), arms[1].pose_jacobian(q[3:])
        e, J = [ck.planar_pose_error(x_1, x_d[0]), ck.planar_pose_error(x_2, x_d[1])], (J_1, J_2)
        v = np.concatenate([ck.task_command(xd, ei, K) for xd, ei in zip(xdot_d, e)])
        qdot = ck.joint_velocity(np.block([[J[0], np.zeros((3, 3))], [np.zeros((3, 3)), J[1]]]), v, mu)
        e_a, e_r = ck.planar_absolute_relative(*e)
        for k, val in (('q', q.copy()), ('qdot', qdot), ('e_a', e_a), ('e_r', e_r), ('e_hands', np.array(e)),
                       ('manipulability', [manipulability(Ji[:2]) for Ji in J])):
            out[k].append(val)
        q = q + h * qdot
    return PlanarRun(t=t, **{k: np.array(v) for k, v in out.items()})


def metrics(r: PlanarRun, since: float = 0.0) -> dict:
    """position_error_max (m: the larger of |p̃_a|, |p̃_r|), orientation_error_max (rad: of |φ̃_a|, |φ̃_r|),
    joint_speed_max (rad/s), manipulability per arm {min, mean, max}, over t >= since."""
    k = r.t >= since - 1e-12
    if not k.any():
        raise ValueError(f'since = {since} s is after the end of the run ({r.t[-1]} s)')
    pos = np.maximum(np.linalg.norm(r.e_a[k, :2], axis=1), np.linalg.norm(r.e_r[k, :2], axis=1))
    ori = np.maximum(np.abs(r.e_a[k, 2]), np.abs(r.e_r[k, 2]))
    w = r.manipulability[k]
    return {'position_error_max': float(pos.max()), 'orientation_error_max': float(ori.max()),
            'joint_speed_max': float(np.abs(r.qdot[k]).max()),
            'manipulability': {b: {'min': float(w[:, i].min()), 'mean': float(w[:, i].mean()),
                                   'max': float(w[:, i].max())} for i, b in enumerate(HANDS)}}


def metrics_text(m: dict) -> str:
    """One line of a :func:`metrics` dict (the cooperative experiments' metrics share its keys)."""
    w = ', '.join(f"{b} {x['min']:.4f}/{x['mean']:.4f}/{x['max']:.4f}" for b, x in m['manipulability'].items())
    return (f"position_error_max {m['position_error_max']:.3e} m, "
            f"orientation_error_max {m['orientation_error_max']:.3e} rad, "
            f"joint_speed_max {m['joint_speed_max']:.4f} rad/s, manipulability min/mean/max {w}")
