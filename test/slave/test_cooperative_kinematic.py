"""Kinematic cooperative control laws (4.6)-(4.7), (4.17), (4.28)-(4.29) and the 4.1.1 planar experiment:
the laws against finite differences of the DIA10's forward kinematics, the closed loop's e^{-Kt} decay, and
the experiment's errors against the thesis's bounds (±2e-3 m, ±5e-3 rad at h = 0.1 s, K = 1)."""

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from coop_teleop_description import load_tree
from coop_teleop_slave import coop_planar as cp
from coop_teleop_slave import cooperative_kinematic as ck
from coop_teleop_slave import cooperative_space as cs
from coop_teleop_slave import quaternion as qu

RNG = np.random.default_rng(411)
TREE = load_tree('motoman_dia10')
ARMS = cp.planar_arms(TREE)


def planar_fd(arm, q, dq, eps=1e-6):
    """d/dε of the planar pose x(q + ε dq) at ε = 0, central differences (angle difference wrapped)."""
    return ck.planar_pose_error(arm.pose_jacobian(q + eps * dq)[0], arm.pose_jacobian(q - eps * dq)[0]) / (2 * eps)


# ---------------------------------------------------------------------------- the inverse
def test_damped_pseudo_inverse_is_the_inverse_the_pseudo_inverse_and_the_damped_least_squares_solution():
    J = RNG.normal(size=(3, 3))
    np.testing.assert_allclose(ck.damped_pseudo_inverse(J), np.linalg.inv(J), atol=1e-12)
    J = RNG.normal(size=(12, 15))
    np.testing.assert_allclose(ck.damped_pseudo_inverse(J), np.linalg.pinv(J), atol=1e-12)
    v, mu = RNG.normal(size=12), 0.05
    qdot = ck.joint_velocity(J, v, mu)
    np.testing.assert_allclose(J.T @ (J @ qdot - v) + mu ** 2 * qdot, 0.0, atol=1e-12)   # ∇(|Jq̇ - v|² + μ²|q̇|²)
    J[5] = J[4]                                                                          # rank-deficient
    with pytest.raises(ValueError, match='mu > 0'):
        ck.damped_pseudo_inverse(J)
    assert np.all(np.isfinite(ck.damped_pseudo_inverse(J, mu)))


# ---------------------------------------------------------------------------- the laws against finite differences
def test_the_planar_arms_are_the_dia10_chains_and_their_jacobians_the_derivative_of_their_pose():
    q_M = np.zeros(TREE.n)
    q = RNG.uniform(-2.0, 2.0, 6)
    q_M[[9, 11, 13]], q_M[[2, 4, 6]] = q[:3], q[3:]         # q10, q12, q14 (left, hand 1); q3, q5, q7 (right)
    T = TREE.ee_transforms(q_M)
    for arm, qi in zip(ARMS, (q[:3], q[3:])):
        x, J = arm.pose_jacobian(qi)
        F = T[arm.branch]
        assert abs(F[2, 3] - 1.337) < 1e-12 and abs(F[2, 2]) < 1e-12       # horizontal plane, approach in it
        np.testing.assert_allclose(x[:2], F[:2, 3], atol=1e-14)
        np.testing.assert_allclose(np.column_stack([planar_fd(arm, qi, e) for e in np.eye(3)]), J, atol=1e-8)


def test_the_planar_law_4_6_4_7_gives_the_commanded_task_velocity():
    q = np.concatenate([cp.initial_joints(a, x) for a, x in zip(ARMS, ck.planar_hand_poses(*cp.reference(3.0)[:2]))])
    q = q + RNG.normal(scale=0.05, size=6)
    x_d = ck.planar_hand_poses(*cp.reference(3.0)[:2])
    xdot_d = ck.planar_hand_poses(*cp.reference(3.0)[2:])
    (x_1, J_1), (x_2, J_2) = ARMS[0].pose_jacobian(q[:3]), ARMS[1].pose_jacobian(q[3:])
    v = np.concatenate([ck.task_command(xdot_d[0], ck.planar_pose_error(x_1, x_d[0]), 1.0),
                        ck.task_command(xdot_d[1], ck.planar_pose_error(x_2, x_d[1]), 1.0)])
    np.testing.assert_allclose(v[:3], xdot_d[0] - ck.planar_pose_error(x_1, x_d[0]), atol=0)    # (4.7)
    qdot = ck.joint_velocity(np.block([[J_1, np.zeros((3, 3))], [np.zeros((3, 3)), J_2]]), v)
    np.testing.assert_allclose(np.concatenate([planar_fd(ARMS[0], q[:3], qdot[:3]), planar_fd(ARMS[1], q[3:], qdot[3:])]),
                               v, atol=1e-8)


def test_the_dia10_law_4_29_with_j_m_gives_the_commanded_hand_twists():
    """(4.29) with the 12 x 15 J_M (D.3b): J_M† v moves both hands (positions and quaternions) with twist v."""
    rng = np.random.default_rng(29)
    q = rng.uniform(-1.5, 1.5, TREE.n)
    J_M = np.vstack([cs.joint_space_jacobian(cs.hand_jacobian(TREE.chain(b), q[TREE.branch_indices(b)]),
                                             TREE.branch_indices(b), TREE.n) for b in ('right', 'left')])
    pdot_d, omega_d, p_err, Q_err = rng.normal(size=(4, 2, 3))
    v = np.concatenate([ck.twist_command(pdot_d[i], omega_d[i], p_err[i], Q_err[i], 10.0, [1.0, 2.0, 3.0])
                        for i in range(2)])
    np.testing.assert_allclose(v[6:], np.concatenate([pdot_d[1] - 10.0 * p_err[1], omega_d[1] - [1, 2, 3] * Q_err[1]]),
                               atol=0)                                          # (4.28)
    qdot = ck.joint_velocity(J_M, v)
    eps = 1e-6 / np.abs(qdot).max()                      # a joint step of 1e-6 rad at most
    for i, b in enumerate(('right', 'left')):
        (pp, Qp), (pm, Qm) = (cs.hand_pose(TREE.ee_transforms(q + s * eps * qdot)[b]) for s in (1, -1))
        Q = cs.hand_pose(TREE.ee_transforms(q)[b])[1]
        np.testing.assert_allclose((pp - pm) / (2 * eps), v[6 * i:6 * i + 3], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(2 * qu.product((Qp - Qm) / (2 * eps), qu.conjugate(Q))[1:], v[6 * i + 3:6 * i + 6],
                                   rtol=1e-6, atol=1e-7)                                   # ω = 2 vec(Q̇ ∗ Q⁻¹)


def test_virtual_stick_twist_moves_the_stick_tip_by_the_command_and_its_error_decays():
    """(4.17) with − K: integrate a free hand (p, Q) carrying a stick r fixed in the hand; the tip error decays
    as e^{-K_p t} and the orientation error as e^{-K_o t/2} (the printed + K makes them grow instead)."""
    r_hand = np.array([0.0, 0.0, 0.4])
    p, Q = np.array([0.5, 0.1, 1.2]), qu.from_axis_angle([0.0, 0.6, 0.8], 0.3)
    p_s_d, Q_d = np.array([0.55, 0.05, 1.6]), qu.from_axis_angle([1.0, 0.0, 0.0], -0.2)
    r = qu.rotate(Q, r_hand)
    v = ck.virtual_stick_twist(np.zeros(3), np.zeros(3), p + r - p_s_d, qu.error_vector(Q, Q_d), r, 2.0, 2.0)
    np.testing.assert_allclose(v[:3] + np.cross(v[3:], r), -2.0 * (p + r - p_s_d), atol=1e-15)   # ṗ_s = ṗ + ω × r
    e0, h = np.linalg.norm(p + r - p_s_d), 1e-3
    for _ in range(1000):                                       # 1 s at K = 2
        r = qu.rotate(Q, r_hand)
        v = ck.virtual_stick_twist(np.zeros(3), np.zeros(3), p + r - p_s_d, qu.error_vector(Q, Q_d), r, 2.0, 2.0)
        p, Q = p + h * v[:3], qu.normalise(Q + h * qu.derivative(Q, v[3:]))
    e1 = np.linalg.norm(p + qu.rotate(Q, r_hand) - p_s_d)
    assert abs(e1 / e0 - math.exp(-2.0)) < 2e-3
    # Q̃_v = sin(θ̃/2) r̃, so ω = -K_o Q̃_v turns θ̃ at rate K_o/2 near zero: e^{-1} after 1 s at K_o = 2
    ratio = np.linalg.norm(qu.error_vector(Q, Q_d)) / np.linalg.norm(qu.error_vector(qu.from_axis_angle(
        [0.0, 0.6, 0.8], 0.3), Q_d))
    assert abs(ratio - math.exp(-1.0)) < 0.01


# ---------------------------------------------------------------------------- the closed loop
def test_an_initial_planar_pose_error_decays_as_e_to_the_minus_k_t():
    """Square J_p: x̃˙ = -K x̃ in continuous time; at h = 1 ms the Euler loop follows x̃0 e^{-Kt} to within
    1 % of x̃0 (the step's (1 - hK)^k vs e^{-Kkh} and O(h) curvature terms) plus the 1e-5-level tracking lag
    the same step gives at zero initial error (test below)."""
    K, h = 2.0, 1e-3
    hands_d = ck.planar_hand_poses(*cp.reference(0.0)[:2])
    q0 = np.concatenate([cp.initial_joints(a, x) for a, x in zip(ARMS, hands_d)]) + [0.04, -0.03, 0.05, -0.05, 0.03, 0.04]
    r = cp.run(h, duration=2.0, K=K, arms=ARMS, q0=q0)
    e0 = r.e_hands[0]
    assert np.abs(e0[:, :2]).max() > 0.01                            # a cm-sized initial error
    predicted = e0[None] * np.exp(-K * r.t)[:, None, None]
    assert np.abs(r.e_hands - predicted).max() < 0.01 * np.abs(e0).max() + 5e-5
    assert np.abs(r.e_hands[-1]).max() < 0.03 * np.abs(e0).max()     # e^{-4} = 1.8 %


def test_the_dia10_loop_4_28_4_29_takes_both_hands_to_their_poses_at_the_gains_rates():
    """J_M† of the 12 x 15 J_M (D.3b), torso shared: J_M J_M† = I, so each hand's position error decays as
    e^{-K_p t} and its orientation error Q̃_v as e^{-K_o t/2} (small angles); Euler at h = 2 ms over 1 s."""
    K, h, rng = 2.0, 2e-3, np.random.default_rng(7)
    q = rng.uniform(-1.0, 1.0, TREE.n)
    cols = {b: TREE.branch_indices(b) for b in ('right', 'left')}

    def hands_and_jacobian(q):
        T = TREE.ee_transforms(q)
        J = np.vstack([cs.joint_space_jacobian(cs.hand_jacobian(TREE.chain(b), q[c]), c, TREE.n) for b, c in cols.items()])
        return [cs.hand_pose(T[b]) for b in cols], J
    start = hands_and_jacobian(q)[0]
    goal = [(p + rng.normal(scale=0.02, size=3), qu.product(qu.from_axis_angle([0.0, 0.0, 1.0], 0.1), Q)) for p, Q in start]
    errors = []
    for _ in range(int(round(1.0 / h)) + 1):
        hands, J_M = hands_and_jacobian(q)
        e = [(p - pd, qu.error_vector(Q, Qd)) for (p, Q), (pd, Qd) in zip(hands, goal)]
        errors.append(e)
        v = np.concatenate([ck.twist_command(np.zeros(3), np.zeros(3), ep, eo, K, K) for ep, eo in e])
        q = q + h * ck.joint_velocity(J_M, v)
    for i in range(2):
        (p0, o0), (p1, o1) = errors[0][i], errors[-1][i]
        # each step moves the hand by h J q̇ = -h K p̃ up to the O(h²) curvature of the arm (5e-6 m here)
        np.testing.assert_allclose(p1, p0 * (1 - h * K) ** (len(errors) - 1), atol=2e-5)
        assert abs(np.linalg.norm(p1) / np.linalg.norm(p0) - math.exp(-K)) < 0.01
        assert abs(np.linalg.norm(o1) / np.linalg.norm(o0) - math.exp(-K / 2)) < 0.01


def test_the_dia10_virtual_stick_loop_4_16_4_17_takes_both_tips_to_their_poses_at_the_gains_rates():
    """(4.16) with J_M† and (4.17) (− K, [I S(r); O I]): sticks as the palette's (C = Q(∓π/2, x)) at both
    hands, both tips and hands off their goal; J_s q̇ is the commanded tip twist, the tip errors decay as
    e^{-K_p t} and the orientation errors as e^{-K_o t/2}; Euler at h = 2 ms over 1 s."""
    K, h, rng = 2.0, 2e-3, np.random.default_rng(17)
    q = rng.uniform(-1.0, 1.0, TREE.n)
    cols = {b: TREE.branch_indices(b) for b in ('left', 'right')}
    C = {b: qu.from_axis_angle([1.0, 0.0, 0.0], a) for b, a in (('left', -math.pi / 2), ('right', math.pi / 2))}
    length = {'left': 0.4, 'right': 0.25}

    def sticks_and_jacobians(q):
        T = TREE.ee_transforms(q)
        out = []
        for b, c in cols.items():
            p, Q = cs.hand_pose(T[b])
            J = cs.joint_space_jacobian(cs.hand_jacobian(TREE.chain(b), q[c]), c, TREE.n)
            out.append((cs.virtual_stick(p, Q, C[b], length[b]), Q, J))
        return out
    goal = [(s.p_s + rng.normal(scale=0.02, size=3), qu.product(qu.from_axis_angle([0.6, 0.0, 0.8], 0.1), Q))
            for s, Q, _ in sticks_and_jacobians(q)]
    errors = []
    for k in range(int(round(1.0 / h)) + 1):
        state = sticks_and_jacobians(q)
        e = [(s.p_s - pd, qu.error_vector(Q, Qd)) for (s, Q, _), (pd, Qd) in zip(state, goal)]
        errors.append(e)
        v = [ck.virtual_stick_twist(np.zeros(3), np.zeros(3), ep, eo, s.r, K, K)
             for (ep, eo), (s, _, _) in zip(e, state)]
        qdot = ck.joint_velocity(np.vstack([J for _, _, J in state]), np.concatenate(v))
        if k == 0:
            for (ep, eo), (s, _, J) in zip(e, state):                  # the tip moves by the command of (4.17)
                np.testing.assert_allclose(cs.stick_jacobian(J, s.r) @ qdot, np.concatenate([-K * ep, -K * eo]),
                                           atol=1e-12)
        q = q + h * qdot
    for i in range(2):
        (p0, o0), (p1, o1) = errors[0][i], errors[-1][i]
        assert np.linalg.norm(p0) > 0.01 and np.linalg.norm(o0) > 0.04      # a cm-sized, 0.1 rad start
        np.testing.assert_allclose(p1, p0 * (1 - h * K) ** (len(errors) - 1), atol=5e-5)
        assert abs(np.linalg.norm(p1) / np.linalg.norm(p0) - math.exp(-K)) < 0.01
        assert abs(np.linalg.norm(o1) / np.linalg.norm(o0) - math.exp(-K / 2)) < 0.01


# ---------------------------------------------------------------------------- the 4.1.1 experiment
def test_4_1_1_at_the_thesis_step_meets_its_bounds_over_the_40_s():
    r = cp.run(0.1, duration=40.0, arms=ARMS)
    m = cp.metrics(r)
    assert np.abs(r.e_hands[0]).max() < 1e-12                        # zero initial pose error, as the thesis's
    assert m['position_error_max'] < 2e-3                            # measured 1.33e-3 m
    assert m['orientation_error_max'] < 5e-3                         # measured 2.84e-3 rad
    assert 1e-3 < m['position_error_max'] and 2e-3 < m['orientation_error_max']   # the Euler lag of h = 0.1 s
    assert m['joint_speed_max'] < 0.4                                # measured 0.37 rad/s
    assert min(w['min'] for w in m['manipulability'].values()) > 0.05   # measured 0.066 (right arm)


def test_4_1_1_at_1_ms_meets_the_bounds_and_its_error_is_the_thesis_steps_scaled_by_h():
    """Shortened to 1.5 s: the error is the Euler lag of the step, O(h) (zero initial error, no transient), so
    over the same window the 1 ms run's error is 1/100 of the 0.1 s run's (measured 103 and 101 over 1 s,
    1.5 s, 2 s and 3 s alike); with that ratio checked here and the 0.1 s run's bound checked over the whole
    40 s above, the 40 s run at 1 ms stays near 1/100 of the bounds (tools/coop_planar.py measures 1.30e-5 m,
    2.83e-5 rad)."""
    fine, coarse = cp.metrics(cp.run(1e-3, duration=1.5, arms=ARMS)), cp.metrics(cp.run(0.1, duration=1.5, arms=ARMS))
    assert fine['position_error_max'] < 2e-3 and fine['orientation_error_max'] < 5e-3
    for k in ('position_error_max', 'orientation_error_max'):
        assert 70 < coarse[k] / fine[k] < 130, (k, coarse[k], fine[k])


def test_the_tool_prints_the_metrics_and_writes_the_json_and_both_figures(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location(
        'coop_planar_tool', Path(__file__).resolve().parents[2] / 'tools' / 'coop_planar.py')
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.main(['--out', str(tmp_path), '--steps', '0.1', '--duration', '2']) == 0
    summary = json.loads((tmp_path / 'coop_planar.json').read_text())
    assert summary['0.1']['run'] == cp.metrics(cp.run(0.1, duration=2.0, arms=ARMS))
    assert 'position_error_max' in capsys.readouterr().out
    for name in ('errors', 'joints'):
        assert (tmp_path / f'coop_planar_{name}_h0p1.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


# ---------------------------------------------------------------------------- input checks
@pytest.mark.parametrize('call, match', [
    (lambda: ck.damped_pseudo_inverse(np.zeros((4, 3))), r'0 < m <= n'),
    (lambda: ck.damped_pseudo_inverse(np.eye(3), -0.1), 'damping must be finite and >= 0'),
    (lambda: ck.damped_pseudo_inverse(np.eye(3), float('nan')), 'damping must be finite and >= 0'),
    (lambda: ck.joint_velocity(np.eye(3), np.zeros(4)), 'one per row of J'),
    (lambda: ck.joint_velocity(np.eye(3), [0.0, np.inf, 0.0]), 'v: every entry must be finite'),
    (lambda: ck.task_command(np.zeros(3), np.zeros(3), -1.0), 'K: expected a gain >= 0'),
    (lambda: ck.task_command(np.zeros(3), np.zeros(2), 1.0), 'two vectors of one length'),
    (lambda: ck.twist_command(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), [1.0, 2.0], 1.0), 'K_p'),
    (lambda: ck.planar_pose_error(np.zeros(2), np.zeros(3)), r'x: expected shape \(\.\.\., 3\)'),
    (lambda: cp.run(0.0, duration=1.0, arms=ARMS), 'h and duration must be finite and > 0'),
    (lambda: cp.run(0.1, duration=1.0, arms=ARMS, q0=np.zeros(5)), r'q0: expected shape \(\.\.\., 6\)'),
    (lambda: cp.run(0.1, duration=1.0, arms=ARMS, q0=np.zeros((2, 6))), 'q0: expected the 6 joints'),
    (lambda: cp.run(0.1, duration=1.0, arms=ARMS, q0=[np.nan] * 6), 'q0: every entry must be finite'),
    (lambda: cp.metrics(cp.run(0.1, duration=1.0, arms=ARMS), since=2.0), 'after the end of the run'),
    (lambda: cp.initial_joints(ARMS[0], [0.0, 2.0, 0.0], iterations=20), 'no joint solution'),
])
def test_bad_input_is_a_clear_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()
