"""Position-controlled slave mode, ROS-free: the servo-spring metering of the slave tank,
the (4.30) contact force, the bridge's reference shaping and configuration checks."""


import numpy as np
import pytest

from coop_teleop_description.scenario import ScenarioError, load_scenario
from coop_teleop_description.scenario_model import validate_scenario
from coop_teleop_msgs.convert import BadMessage, position_request_from_msg, position_request_msg
from coop_teleop_hardware.config import BridgeConfig
from coop_teleop_hardware.force_model import deformation_forces, object_length_from_poses
from coop_teleop_hardware.reference import ReferenceShaper
from coop_teleop_slave.arm_request import PositionRequest
from coop_teleop_slave.slave_side import SlaveTankSide
from coop_teleop_slave.transport_control import TransportArmController

ARMS = ('right', 'left')


def references(q_ref: dict) -> dict:
    return {a: PositionRequest(r, np.zeros(len(r))) for a, r in q_ref.items()}


@pytest.fixture(scope='module')
def scenario():
    return load_scenario('transport_rr_planar')


def test_servo_metering_is_the_work_of_the_virtual_servo_torque_and_the_tank_never_goes_negative(scenario):
    side = SlaveTankSide(scenario)
    tank = side.port.tank
    K = side.servo_stiffness
    assert side.position_mode and K == 20.0
    rng = np.random.default_rng(3)
    q = {'right': np.array([1.15, 1.54, 0.45]), 'left': np.array([1.99, -1.54, -0.45])}
    expected, approved_prev, q_prev = 0.0, None, None
    levels, saturated = [], 0
    for k in range(600):
        # requests up to 0.2 rad from the arm: big enough to drain the 2 J tank within the run
        req = {a: q[a] + rng.uniform(-0.2, 0.2, 3) for a in ARMS}
        dq = {a: rng.normal(0, 0.1, 3) for a in ARMS}
        out = side.serve_position(k * 10_000_000, q, dq, references(req), {a: np.zeros(3) for a in ARMS})
        if approved_prev is not None:
            expected += sum(K * (approved_prev[a] - q_prev[a]) @ (q[a] - q_prev[a]) for a in ARMS)   # (2.11)
        assert tank.ledger.metered == pytest.approx(expected, rel=1e-12, abs=1e-12)
        levels.append(tank.level)
        saturated += tank.last_saturated
        for a in ARMS:
            cmd = out.commands[a]
            assert np.all(np.isfinite(cmd))
            # the approved reference lies between q and the request, per joint (k_s in [0, 1], (2.16) clips)
            lo, hi = np.minimum(q[a], req[a]), np.maximum(q[a], req[a])
            assert np.all(cmd >= lo - 1e-12) and np.all(cmd <= hi + 1e-12)
        approved_prev, q_prev = {a: out.commands[a].copy() for a in ARMS}, {a: q[a].copy() for a in ARMS}
        # the servo moves the arm towards the approved reference (first order, 10 ms of 20 ms)
        q = {a: q[a] + (out.commands[a] - q[a]) * (1 - np.exp(-0.5)) for a in ARMS}
    assert min(levels) >= 0.0
    assert saturated > 100                     # the saturation did work (the test would pass vacuously otherwise)
    assert abs(tank.balance_error()) < 1e-9


def test_empty_tank_holds_the_arm_where_it_is(scenario):
    s = scenario.mapping()
    s['tanks']['slave']['initial_J'] = 0.0
    s['tanks']['slave']['beta'] = 0.0
    side = SlaveTankSide(validate_scenario(s))
    q = {'right': np.array([1.0, 1.5, 0.4]), 'left': np.array([2.0, -1.5, -0.4])}
    req = {a: q[a] + 0.05 for a in ARMS}
    out = side.serve_position(0, q, {a: np.zeros(3) for a in ARMS}, references(req), {a: np.zeros(3) for a in ARMS})
    for a in ARMS:
        np.testing.assert_array_equal(out.commands[a], q[a])    # q_ref* = q: the analogue of Remark 4


def test_partly_full_tank_scales_the_reference_offset_by_k_s(scenario):
    s = scenario.mapping()
    s['tanks']['slave'].update(initial_J=0.5, beta=0.0, limit=1e6)
    side = SlaveTankSide(validate_scenario(s))
    q = {'right': np.array([1.0, 1.5, 0.4]), 'left': np.array([2.0, -1.5, -0.4])}
    req = {a: q[a] + np.array([0.001, -0.002, 0.0005]) for a in ARMS}
    out = side.serve_position(0, q, {a: np.zeros(3) for a in ARMS}, references(req), {a: np.zeros(3) for a in ARMS})
    k_s = 0.5 / 2.0                                                          # (2.15b): E / E_d
    for a in ARMS:
        np.testing.assert_allclose(out.commands[a], q[a] + k_s * (req[a] - q[a]), rtol=0, atol=1e-15)


def test_position_mode_needs_a_servo_model(scenario):
    s = scenario.mapping()
    del s['hardware']['servo']
    with pytest.raises(ScenarioError, match='hardware.servo.stiffness'):
        SlaveTankSide(validate_scenario(s))
    s['hardware']['servo'] = {'stiffness': -1.0}
    with pytest.raises(ScenarioError, match='stiffness'):
        SlaveTankSide(validate_scenario(s))


def test_velocity_mode_controller_returns_the_integrated_reference_and_holds_in_place(scenario):
    from coop_teleop_slave.arm_control import MasterCommand
    c = TransportArmController.from_scenario(scenario, 'right')
    assert c.position_mode
    q = np.array(scenario.arms[0].q0)
    q_ref, qdot_ref = c.hold_request(q, np.zeros(3)).arrays()
    np.testing.assert_array_equal(q_ref, q)
    assert not np.any(qdot_ref)
    cmd = MasterCommand()
    cmd.update('velocity', np.array([0.0, 0.01, 0.0]), 0)
    cmd.update('grasp_force', 10.0, 0)
    ee = c.ctrl.arm.ee_position(q)
    request, diag = c.request(1_000_000, q, np.zeros(3), np.array([-2.0, 0, 0]), ee, cmd)
    q_ref, qdot_ref = request.arrays()
    np.testing.assert_allclose(q_ref, q + scenario.dt_s * qdot_ref, atol=1e-15)   # q_ref = integral of u
    assert np.linalg.norm(qdot_ref) > 0 and diag is not None


def test_deformation_force_is_4_30():
    k, L = 500.0, 0.208
    normals = {'right': np.array([-1.0, 0, 0]), 'left': np.array([1.0, 0, 0])}
    for pr, pl in (((0.1, 0.5, 0), (-0.1, 0.5, 0)), ((0.13, 0.42, 0), (-0.05, 0.6, 0)), ((0.2, 0.5, 0), (-0.1, 0.5, 0))):
        pr, pl = np.array(pr), np.array(pl)
        f = deformation_forces({'right': pr, 'left': pl}, normals, L, k)
        pcx = (pr[0] + pl[0]) / 2
        delta = abs(pcx - pr[0]) - L / 2                                   # (4.30)
        assert f['right'] == pytest.approx(k * max(-delta, 0.0) * normals['right'])
        assert f['left'] == pytest.approx(k * max(-delta, 0.0) * normals['left'])
    # released contact: no pull
    f = deformation_forces({'right': np.array([0.3, 0.5, 0]), 'left': np.array([-0.3, 0.5, 0])}, normals, L, k)
    assert not np.any(f['right']) and not np.any(f['left'])
    L0 = object_length_from_poses({'right': np.array([0.1, 0.5, 0]), 'left': np.array([-0.1, 0.5, 0])},
                                  normals, 2.0, k)
    assert L0 == pytest.approx(0.2 + 2 * 2.0 / k)


def test_reference_shaper_never_jumps_and_extrapolates_a_capped_distance():
    s = ReferenceShaper(3, max_speed=1.0, extrapolate_max_s=0.02)
    assert s.next(0.0, 0.002) is None                                       # nothing before a restart
    q = np.array([0.1, 0.2, 0.3])
    s.restart(q)
    np.testing.assert_array_equal(s.next(0.0, 0.002), q)                    # holds the measured q
    s.command(q + 0.5, 0.0)                                                 # far away: rate-limited
    refs = [s.next(0.002 * i, 0.002) for i in range(1, 400)]
    steps = np.abs(np.diff(np.vstack([q] + refs), axis=0)).max(axis=1)
    assert steps.max() <= 1.0 * 0.002 + 1e-15
    np.testing.assert_allclose(refs[-1], q + 0.5)
    s.command(q + 0.51, 0.01)                                               # 1 rad/s estimated velocity
    np.testing.assert_allclose(s.target(0.015), q + 0.51 + 0.005)
    np.testing.assert_allclose(s.target(1.0), q + 0.51 + 0.02)              # capped at extrapolate_max_s
    with pytest.raises(ValueError):
        s.command([np.nan, 0, 0], 0.02)
    with pytest.raises(ValueError):
        s.command([0, 0], 0.02)
    assert s.rejected == 2 and np.all(np.isfinite(s.target(0.03)))


def test_position_request_codec_keeps_wall_clock_stamps_exact():
    t = 1_797_205_871_123_456_789
    m = position_request_msg(t, [1.0, 2.0, 3.0], [0.1, 0.2, 0.3])
    stamp, q_ref, qdot_ref = position_request_from_msg(m, 3)
    assert stamp == t
    np.testing.assert_array_equal(q_ref, [1, 2, 3])
    np.testing.assert_array_equal(qdot_ref, [0.1, 0.2, 0.3])
    with pytest.raises(BadMessage):
        position_request_from_msg(m, 4)
    m.data[4] = float('nan')
    with pytest.raises(BadMessage):
        position_request_from_msg(m, 3)
    m = position_request_msg(t, [1.0], [0.1])
    m.data[1] = 2e9
    with pytest.raises(BadMessage, match='stamp'):
        position_request_from_msg(m, 1)


@pytest.mark.parametrize('override, match', [
    ('hardware.rate_hz=-5', 'rate_hz'),
    ('hardware.bogus=1', 'bogus'),
    ('hardware.arms.right.url=http://x', 'url'),
    ('hardware.arms.right.style=ethercat', 'style'),
    ('hardware.force.source=magic', 'source'),
    ('hardware.force.source=service', 'force_url'),
    ('hardware.retry.factor=0.5', 'factor'),
    ('hardware.arms.extra={url: "rr+tcp://127.0.0.1:1?service=x"}', 'unknown'),
])
def test_bad_hardware_sections_are_named(override, match):
    with pytest.raises(ScenarioError, match=match):
        BridgeConfig.from_scenario(load_scenario('transport_rr_planar', [override]))


def test_the_scenario_parses():
    cfg = BridgeConfig.from_scenario(load_scenario('transport_rr_planar'))
    assert cfg.rate_hz == 500.0 and set(cfg.arms) == set(ARMS) and cfg.force_source == 'deformation'
