"""The palette experiment of thesis 4.1.2 as a kinematic simulation: the symmetric formulation with virtual
sticks (4.8)-(4.17) on the DIA10.

Robot.  The 15-joint DIA10 tree and J_M (D.3b), as in :mod:`coop_3d` (hand 1 the left arm, hand 2 the right),
with the hands' own frames (no premultiplied rotation).

Virtual sticks (4.10)-(4.11): r_L = 0.4 R_vL z, r_R = l_R R_vR z with R_v = R(Q ∗ C); the tips are
p_s = p + r (4.14).  The thesis rotates the sticks by C_L = Q(π/2, x), C_R = Q(−π/2, x) "such that they face
each other".  In this model the left arm is the one at y < 0 (its shoulder at y = −0.38 m), and with the
hands at the initial orientation Q(π/2, y) of (4.12a) those signs point both sticks outward (r_L along −y
from the left hand, r_R along +y from the right one), so the tips could not meet between the hands.  The
signs are swapped, C_L = Q(−π/2, x), C_R = Q(π/2, x) (:data:`STICKS`): the sticks face each other as the text
says, the tips meet at p_a^d(0) = (0.6, 0, 1.3) m with the hands 0.8 m apart.

Reference (4.8), (4.9), (4.12): p_a^d = (0.6, 0, 1.3) + 0.1 sin(πt/6) (1, 1, 1) m; l_R = 0.4 (1 − |sin(πt/2)|) m;
Q_a^d = Q((π/8) sin(πt/8), −x) ∗ Q(π/2, y), Q_r^d = Q((π/8) sin(πt/8), y), Q_L^d = Q_a^d, Q_R^d = Q_a^d ∗ Q_r^d;
ω_L^d = −φ̇ x, ω_R^d = ω_L^d + R_a^d φ̇ y (φ = (π/8) sin(πt/8)).  In the symmetric formulation both tips follow
the same point, p_sL^d = p_sR^d = p_a^d and ṗ_sL^d = ṗ_sR^d = ṗ_a^d (the text below (4.14), p_r^d = 0; the
matrix printed in (4.14) would give p_sL^d = p_a^d / 2 and is not used).

Control (4.16)-(4.17): v_i = virtual_stick_twist (− K_p p̃_s, − K_o Q̃_v, [I S(r); O I]: the sign and the stick
transformation of :mod:`cooperative_kinematic`), q̇ = J_M† [v_L; v_R] with the damped pseudo-inverse.  (4.17)
treats the stick as rigid; (4.9) changes l_R by up to 0.4·π/2 = 0.63 m/s, so with ``length_feedforward`` (the
default) the right hand's desired velocity also carries − l̇_R R_vR z, the velocity at which the hand must
move for its tip to stay put.  Without it (the law as printed) the right tip lags by about l̇_R / K_p.
The thesis gives no gains or step for 4.1.2: K_p = K_o = 10 and h = 1 ms, as in 4.2.1.

Initial joints: the exact solution of the tips' and hands' poses at t = 0 (zero initial error) by Newton
steps from :data:`SEED`.  Kinematic, as the thesis's simulation: no dynamics, joint limits or collisions.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import cooperative_kinematic as ck
from . import cooperative_space as cs
from . import quaternion as qu
from .coop_3d import Dia10Hands, pose_metrics

__all__ = ['P_A_0', 'STICK_L', 'K_P', 'K_O', 'MU', 'STICKS', 'SEED', 'Reference', 'reference', 'sticks',
           'palette_robot', 'initial_joints', 'RunPalette', 'run', 'metrics']

P_A_0 = (0.6, 0.0, 1.3)            # (4.8), m
STICK_L = 0.4                      # (4.9), (4.10): the left stick, and the right one's longest, m
K_P = K_O = 10.0
# damping μ of J_M† (m, rad), as coop_3d.MU: the median of J_M's smallest singular value over the run is 0.11, where μ
# costs nothing, and falls to 0.004 where the right arm passes near a singularity, where μ caps |q̇| at |v|/(2μ)
MU = 1e-3
_X, _Y = np.eye(3)[:2]
STICKS = (qu.from_axis_angle(_X, -math.pi / 2), qu.from_axis_angle(_X, math.pi / 2))   # C_L, C_R (see above)
# q_M (D.3a) near the initial poses: of 47 Newton solutions from 60 uniform random seeds, the one whose arms kept
# the largest smallest manipulability over a 12 s run (both >= 0.14); angles wrapped into [−π, π)
SEED = (0.3023, -0.16956, 2.48138, -2.77133, -1.59062, 3.07769, -0.97069, 1.85882, 2.15992, -0.97515,
        1.72523, 2.35389, -0.17483, -1.44782, 2.77219)


class Reference(NamedTuple):
    p_s: np.ndarray       # (..., 3) p_a^d, the desired point of both tips, m
    v_s: np.ndarray       # (..., 3) ṗ_a^d, m/s
    length: np.ndarray    # (..., 2) l_L = 0.4, l_R (4.9), m
    length_rate: np.ndarray   # (..., 2) 0, l̇_R, m/s
    Q: np.ndarray         # (..., 2, 4) Q_L^d, Q_R^d (4.12c)
    omega: np.ndarray     # (..., 2, 3) ω_L^d, ω_R^d, rad/s


def reference(t) -> Reference:
    """(4.8), (4.9), (4.12) at the times t (s, scalar or array)."""
    t = qu.finite_array('t', t, ())
    s6 = np.sin(math.pi * t / 6.0)[..., None]
    p_s = np.asarray(P_A_0) + 0.1 * s6 * np.ones(3)
    v_s = 0.1 * math.pi / 6.0 * np.cos(math.pi * t / 6.0)[..., None] * np.ones(3)
    sn = np.sin(math.pi * t / 2.0)
    l_R = STICK_L * (1.0 - np.abs(sn))
    l_R_dot = -STICK_L * math.pi / 2.0 * np.cos(math.pi * t / 2.0) * np.sign(sn)
    phi = math.pi / 8.0 * np.sin(math.pi * t / 8.0)
    phi_dot = (math.pi / 8.0) ** 2 * np.cos(math.pi * t / 8.0)
    Q_a = qu.product(qu.from_axis_angle(-_X, phi), qu.from_axis_angle(_Y, math.pi / 2))
    Q_R = qu.product(Q_a, qu.from_axis_angle(_Y, phi))
    w_L = -phi_dot[..., None] * _X
    w_R = w_L + qu.rotate(Q_a, phi_dot[..., None] * _Y)
    return Reference(p_s, v_s, np.stack([np.full_like(l_R, STICK_L), l_R], axis=-1),
                     np.stack([np.zeros_like(l_R_dot), l_R_dot], axis=-1),
                     np.stack([Q_a, Q_R], axis=-2), np.stack([w_L, w_R], axis=-2))


def sticks(hands, length):
    """[(r_i, unit direction R_vi z)] of hands [(p_i, Q_i)] with stick lengths (l_L, l_R) (4.10)-(4.11)."""
    return [cs.virtual_stick(p, Q, C, L)[1:] for (p, Q), C, L in zip(hands, STICKS, length)]


def palette_robot() -> Dia10Hands:
    """The DIA10's hands in their own frames."""
    return Dia10Hands(premultiply=(qu.IDENTITY, qu.IDENTITY))


def _errors(hands, ref_k):
    """([(p̃_s, Q̃_v)] of both hands, their sticks) at one reference sample (4.13), (4.15)."""
    st = sticks(hands, ref_k.length)
    return [(p + r - ref_k.p_s, qu.error_vector(Q, Qd)) for (p, Q), (r, _), Qd in zip(hands, st, ref_k.Q)], st


def initial_joints(robot: Dia10Hands, seed=SEED, iterations: int = 100) -> np.ndarray:
    """q_M with both tips at p_a^d(0) and the hands at Q_L^d(0), Q_R^d(0), by Newton steps from ``seed``."""
    ref_0 = reference(0.0)
    q = qu.finite_array('seed', seed, (robot.n,)).copy()
    for _ in range(iterations):
        hands, J, _ = robot.state(q)
        errs, _ = _errors(hands, ref_0)
        e = np.concatenate([np.concatenate([ep, 2.0 * eo]) for ep, eo in errs])
        if np.abs(e).max() < 1e-12:
            return q
        q = q - ck.joint_velocity(J, e, MU if np.abs(e).max() > 1e-4 else 0.0)
    raise ValueError('no joint solution for the initial palette poses from this seed')


class RunPalette(NamedTuple):
    t: np.ndarray               # (N,) s
    q: np.ndarray               # (N, 15) q_M, rad
    qdot: np.ndarray            # (N, 15) rad/s, the command applied over [t_k, t_k + h)
    e_tip: np.ndarray           # (N, 2, 3) p̃_sL, p̃_sR (4.13), m
    e_o: np.ndarray             # (N, 2, 3) Q̃_v,L, Q̃_v,R (4.15)
    tip_gap: np.ndarray         # (N,) |p_sR − p_sL|: the symmetric formulation's objective, m
    manipulability: np.ndarray  # (N, 2) left, right


def run(h: float = 1e-3, duration: float = 40.0, K_p: float = K_P, K_o: float = K_O, mu: float = MU,
        length_feedforward: bool = True, robot=None, q0=None) -> RunPalette:
    """4.1.2 at integration step h (s) for ``duration`` s (explicit Euler of q̇ = J_M† [v_L; v_R])."""
    if not (h > 0.0 and math.isfinite(h)) or not (duration > 0.0 and math.isfinite(duration)):
        raise ValueError(f'h and duration must be finite and > 0, got {h!r}, {duration!r}')
    robot = robot if robot is not None else palette_robot()
    q = initial_joints(robot) if q0 is None else qu.finite_array('q0', q0, (robot.n,)).copy()
    t = np.arange(int(round(duration / h)) + 1) * h
    ref = reference(t)
    out = {k: [] for k in ('q', 'qdot', 'e_tip', 'e_o', 'tip_gap', 'manipulability')}
    for k in range(len(t)):
        ref_k = Reference(*(f[k] for f in ref))
        hands, J_M, w = robot.state(q)
        errs, st = _errors(hands, ref_k)
        v = []
        for i, ((ep, eo), (r, u)) in enumerate(zip(errs, st)):
            v_tip = ref_k.v_s - (ref_k.length_rate[i] * u if length_feedforward else 0.0)
            v.append(ck.virtual_stick_twist(v_tip, ref_k.omega[i], ep, eo, r, K_p, K_o))
        qdot = ck.joint_velocity(J_M, np.concatenate(v), mu)
        for name, val in (('q', q.copy()), ('qdot', qdot), ('e_tip', [e[0] for e in errs]),
                          ('e_o', [e[1] for e in errs]), ('tip_gap', np.linalg.norm(errs[1][0] - errs[0][0])),
                          ('manipulability', w)):
            out[name].append(val)
        q = q + h * qdot
    return RunPalette(t=t, **{k: np.array(v) for k, v in out.items()})


def metrics(r: RunPalette, since: float = 0.0) -> dict:
    """Over t >= since: position_error_max (m, the larger tip error |p̃_s|), orientation_error_max (rad, the larger
    rotation angle of Q̃_L, Q̃_R), joint_speed_max (rad/s), manipulability per arm, and tip_gap_max (m)."""
    m = pose_metrics(r.t, r.e_tip, r.e_o, r.qdot, r.manipulability, since)
    m['tip_gap_max'] = float(r.tip_gap[r.t >= since - 1e-12].max())
    return m
