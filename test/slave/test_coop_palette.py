"""The palette experiment of 4.1.2 (coop_teleop_slave.coop_palette): the reference (4.8)-(4.12) against finite
differences, the initial pose (tips together, sticks facing each other), the virtual-stick law keeping both
tips on the desired point, the lag of the law as printed, and the tool's outputs. The 40 s figures are in
docs/cooperative.md (tools/coop_palette.py)."""

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from coop_teleop_slave import coop_palette as cp, quaternion as qu

ROBOT = cp.palette_robot()
SHORT_S = 0.6


@pytest.fixture(scope='module')
def runs():
    return {ff: cp.run(duration=SHORT_S, length_feedforward=ff, robot=ROBOT) for ff in (True, False)}


def test_the_reference_at_the_start_is_the_printed_pose():
    ref = cp.reference(0.0)
    np.testing.assert_allclose(ref.p_s, [0.6, 0.0, 1.3])
    np.testing.assert_allclose(ref.length, [0.4, 0.4])
    Q_y = qu.from_axis_angle(np.eye(3)[1], math.pi / 2)
    np.testing.assert_allclose(ref.Q, [Q_y, Q_y], atol=1e-15)


@pytest.mark.parametrize('t', [0.7, 3.3, 9.1])       # away from the kinks of |sin(πt/2)| at even t
def test_reference_rates_are_the_derivatives_of_the_reference(t):
    dt = 1e-6
    a, b, ref = cp.reference(t - dt), cp.reference(t + dt), cp.reference(t)
    np.testing.assert_allclose((b.p_s - a.p_s) / (2 * dt), ref.v_s, atol=1e-8)
    np.testing.assert_allclose((b.length - a.length) / (2 * dt), ref.length_rate, atol=1e-7)
    for i in range(2):                                  # Q̇ = ½ [0, ω] ∗ Q (appendix C)
        np.testing.assert_allclose((b.Q[i] - a.Q[i]) / (2 * dt), qu.derivative(ref.Q[i], ref.omega[i]), atol=1e-8)


def test_the_initial_tips_meet_and_the_sticks_face_each_other():
    q0 = cp.initial_joints(ROBOT)
    hands, _, w = ROBOT.state(q0)
    (r_L, _), (r_R, _) = cp.sticks(hands, cp.reference(0.0).length)
    (p_L, _), (p_R, _) = hands
    np.testing.assert_allclose(p_L + r_L, [0.6, 0.0, 1.3], atol=1e-12)
    np.testing.assert_allclose(p_R + r_R, [0.6, 0.0, 1.3], atol=1e-12)
    assert p_L[1] < 0 < p_R[1]                          # the left arm is on the y < 0 side in this model
    assert np.dot(r_L, p_R - p_L) > 0 and np.dot(r_R, p_L - p_R) > 0
    assert math.isclose(np.linalg.norm(p_R - p_L), 0.8, abs_tol=1e-9)
    assert w.min() > 0.1


def test_with_the_length_fed_forward_both_tips_stay_on_the_desired_point(runs):
    m = cp.metrics(runs[True], since=0.0)
    # measured on this run: 0.63 mm at the kink of |sin(πt/2)| at t = 0 (l̇_R jumps to -0.63 m/s), then
    # falling as e^(-K_p t): 0.08 mm after 0.2 s
    assert m['position_error_max'] < 1e-3 and m['tip_gap_max'] < 1e-3
    assert cp.metrics(runs[True], since=0.3)['position_error_max'] < 1e-4
    assert m['orientation_error_max'] < 1e-4
    assert all(v['min'] > 0.1 for v in m['manipulability'].values())


def test_the_law_as_printed_lags_by_the_length_rate_over_the_gain(runs):
    r, k = runs[False], int(round(0.5 / 1e-3))
    lag = np.linalg.norm(r.e_tip[k, 1])
    expected = abs(cp.reference(0.5).length_rate[1]) / cp.K_P       # 44 mm: l̇_R(0.5 s) / K_p
    assert lag == pytest.approx(expected, rel=0.15)                 # measured 1.12 of it (the lag of a first-order loop)
    assert np.linalg.norm(r.e_tip[k, 0]) < 1e-3                    # the left stick's length is constant


@pytest.mark.parametrize('kwargs', [dict(h=0.0), dict(h=math.nan), dict(duration=-1.0), dict(q0=np.zeros(14))])
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        cp.run(robot=ROBOT, **{'duration': 0.01, **kwargs})


def test_the_tool_writes_its_metrics_and_figures(tmp_path):
    spec = importlib.util.spec_from_file_location(
        'coop_palette_tool', Path(__file__).resolve().parents[2] / 'tools' / 'coop_palette.py')
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.main(['--out', str(tmp_path), '--duration', '0.05']) == 0
    summary = json.loads((tmp_path / 'coop_palette.json').read_text())
    assert set(summary) == {'feedforward', 'printed'} and 'tip_gap_max' in summary['printed']['run']
    for law in ('feedforward', 'printed'):
        for kind in ('errors', 'joints'):
            assert (tmp_path / f'coop_palette_{law}_{kind}.png').stat().st_size > 10_000
