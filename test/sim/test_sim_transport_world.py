"""Tests of the transport world behind the plant node (scenario transport_base)."""

import math

import numpy as np
import pytest

from coop_teleop_description.scenario import ScenarioError, load_scenario
from coop_teleop_description.scenario_model import validate_scenario
from coop_teleop_sim.transport_world import TransportWorld, save_snapshot
from coop_teleop_sim.world import build_world

SQUEEZE = 2.0      # transport_base object.initial_squeeze_N
NOISE = 0.1        # transport_base plant.force_noise_std


def scenario(*overrides):
    return load_scenario('transport_base', list(overrides))


def zero(world):
    return {a: np.zeros(len(world.joint_names[a])) for a in world.arm_names}


@pytest.fixture(scope='module')
def base_world():
    w = TransportWorld(scenario())
    yield w
    w.close()


def planar3_ik(base_xy, target_xy, phi, elbow=1.0):
    """Planar 3R IK (a = 0.39, 0.33, 0.21): end-effector at target, last link at angle phi."""
    a1, a2, a3 = 0.39, 0.33, 0.21
    wx = target_xy[0] - a3 * math.cos(phi) - base_xy[0]
    wy = target_xy[1] - a3 * math.sin(phi) - base_xy[1]
    c2 = (wx * wx + wy * wy - a1 * a1 - a2 * a2) / (2 * a1 * a2)
    q2 = elbow * math.acos(c2)
    q1 = math.atan2(wy, wx) - math.atan2(a2 * math.sin(q2), a1 + a2 * math.cos(q2))
    return [q1, q2, phi - q1 - q2]


def test_build_world_dispatches_to_transport():
    w = build_world(scenario())
    try:
        assert isinstance(w, TransportWorld)
        assert w.arm_names == ['right', 'left']
    finally:
        w.close()


def test_sensor_shapes_and_attributes(base_world):
    w = base_world
    assert w.dt == 1e-3 and w.t == 0.0
    assert w.joint_names == {'right': ['joint1', 'joint2', 'joint3'], 'left': ['joint1', 'joint2', 'joint3']}
    r = w.sensors()
    assert list(r) == ['right', 'left']
    for a, x in r.items():
        assert x.q.shape == x.dq.shape == x.effort.shape == (3,)
        assert x.force.shape == x.ee_position.shape == (3,)
        np.testing.assert_allclose(x.q, scenario().arms[w.arm_names.index(a)].q0)
        np.testing.assert_array_equal(x.effort, 0.0)
    np.testing.assert_allclose(r['right'].ee_position, [0.1, 0.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(r['left'].ee_position, [-0.1, 0.5, 0.0], atol=1e-6)
    p_o, v_o = w.object_state()
    np.testing.assert_allclose(p_o, [0.0, 0.5, 0.0])
    np.testing.assert_array_equal(v_o, 0.0)


def test_initial_grasp_force_is_the_squeeze_along_each_normal(base_world):
    w = base_world
    normals = {'right': np.array([-1.0, 0, 0]), 'left': np.array([1.0, 0, 0])}
    gt = w.ground_truth()
    for a, d in normals.items():
        # true f_i = squeeze d_i exactly (the contacts are set from the arms' q0)
        np.testing.assert_allclose(gt['force_true'][a], SQUEEZE * d, atol=1e-9)
        assert not gt['released'][a]
        assert gt['normal_deformation'][a] == pytest.approx(SQUEEZE / 500.0)
        # measured: plus N(0, 0.1) per axis
        f = w.sensors()[a].force
        assert f @ d == pytest.approx(SQUEEZE, abs=5 * NOISE)
        assert 0.0 < np.linalg.norm(f - SQUEEZE * d) < 5 * NOISE * math.sqrt(3)


@pytest.mark.parametrize('engine', ['pybullet', 'rigid'])
def test_zero_torque_moves_only_through_the_preload(engine):
    """Gravity off, zero torque.  Without preload nothing moves (|Δq| = 0 to 1e-12).
    With the 2 N preload the springs push the arms apart (measured, both engines
    alike: at 0.1 s the end-effectors moved ±2.6 mm along x (and -0.2 mm in y),
    max |Δq| = 0.017 rad; at 1 s ±4.8 cm, max |Δq| = 0.28 rad and both contacts are
    released, the arms have let go), while the object stays at p_o to 2e-4 m."""
    w = TransportWorld(scenario('plant.engine=' + engine, 'object.initial_squeeze_N=0.0'))
    try:
        q0 = {a: x.q for a, x in w.sensors().items()}
        for _ in range(100):
            w.step(zero(w))
        for a, x in w.sensors().items():
            np.testing.assert_allclose(x.q, q0[a], atol=1e-12)
            np.testing.assert_allclose(x.force, 0.0, atol=5 * NOISE)
    finally:
        w.close()
    w = TransportWorld(scenario('plant.engine=' + engine))
    try:
        r0 = w.sensors()
        for _ in range(100):
            w.step(zero(w))
        r = w.sensors()
        assert w.t == pytest.approx(0.1)
        dx_right = r['right'].ee_position - r0['right'].ee_position
        dx_left = r['left'].ee_position - r0['left'].ee_position
        assert 5e-4 < dx_right[0] < 1e-2 and -1e-2 < dx_left[0] < -5e-4    # pushed apart, along -d_i
        for a in w.arm_names:
            assert np.max(np.abs(r[a].q - r0[a].q)) < 0.05
        p_o, _ = w.object_state()
        assert np.linalg.norm(p_o - [0.0, 0.5, 0.0]) < 2e-3
    finally:
        w.close()


def vertical_scenario(engine='pybullet'):
    """Arms rotated into the vertical x-z plane (base roll = 90°), gravity on.  A soft
    object without preload (no contact force on the arms) isolates the hold."""
    sc = scenario('plant.gravity=[0.0, 0.0, -9.81]', 'plant.engine=' + engine,
                  'plant.force_noise_std=0.0',
                  'object.position=[0.0, 0.0, 0.5]', 'object.initial_squeeze_N=0.0',
                  'object.stiffness=1.0e-6').mapping()
    for spec in sc['arms']:
        spec['base_rpy'] = [math.pi / 2, 0.0, 0.0]
    return validate_scenario(sc)


@pytest.mark.parametrize('engine', ['pybullet', 'rigid'])
def test_hold_command_keeps_an_arm_still_under_gravity(engine):
    w = TransportWorld(vertical_scenario(engine))
    try:
        np.testing.assert_allclose(w.sensors()['right'].ee_position, [0.1, 0.0, 0.5], atol=1e-6)
        g = w.hold_command('right')
        assert np.linalg.norm(g) > 1.0          # gravity really acts on the joints
        q0 = {a: x.q for a, x in w.sensors().items()}
        for _ in range(300):
            # right held, left limp
            w.step({'right': w.hold_command('right'), 'left': np.zeros(3)})
        r = w.sensors()
        # measured: 2e-9 rad, 2e-8 rad/s after 0.3 s (both engines)
        assert np.max(np.abs(r['right'].q - q0['right'])) < 1e-6
        assert np.max(np.abs(r['right'].dq)) < 1e-5
        assert np.max(np.abs(r['left'].q - q0['left'])) > 0.05   # falls without the hold
        np.testing.assert_allclose(r['right'].effort, w.hold_command('right'), atol=1e-6)
    finally:
        w.close()


def _contact_torque(w, arm):
    """J(q)ᵀ f with the plant's true Jacobian and force (gravity off: the brake's whole static torque)."""
    import pinocchio as pin
    i = w.arm_names.index(arm)
    model, data, ee = w._pin[arm]
    J = pin.computeFrameJacobian(model, data, w.sensors()[arm].q, ee, pin.LOCAL_WORLD_ALIGNED)[:3]
    return J.T @ w.ground_truth()['force_true'][arm]


def test_hold_command_brakes_where_the_arm_is_with_the_grasp_it_had():
    w = TransportWorld(scenario())
    try:
        d0 = w.ground_truth()['normal_deformation']
        assert min(d0.values()) > 1e-3                      # a squeezed grasp to keep
        np.testing.assert_allclose(w.hold_command('left'), _contact_torque(w, 'left'), atol=1e-12)
        for _ in range(1000):                               # 1 s with both arms braked
            w.step({a: w.hold_command(a) for a in w.arm_names})
        gt = w.ground_truth()
        for a in w.arm_names:
            # measured: the deformation changes by < 1 % (the brake spring gives a little)
            assert abs(gt['normal_deformation'][a] - d0[a]) < 0.02 * d0[a], (a, d0, gt['normal_deformation'])
            assert not gt['ever_released'][a]
        assert np.linalg.norm(gt['object_velocity']) < 1e-3
        # a sample without the hold ends the brake: the next hold latches where the arm is then,
        # with the torque it had then (zero here; damping on top): no torque step
        for _ in range(20):
            w.step(zero(w))
        dq = w.sensors()['left'].dq
        assert np.linalg.norm(dq) > 1e-3
        np.testing.assert_allclose(w.hold_command('left'), -TransportWorld.HOLD_DAMPING * dq, atol=1e-9)
        with pytest.raises(KeyError, match='unknown arm'):
            w.hold_command('middle')
    finally:
        w.close()


def three_arm_scenario():
    sc = scenario().mapping()
    base, target = (0.0, 1.1), (0.0, 0.6)
    q0 = planar3_ik(base, target, -math.pi / 2)
    sc['arms'].append({'name': 'top', 'robot': 'planar3', 'base_xyz': [0.0, 1.1, 0.0],
                       'base_rpy': [0.0, 0.0, 0.0], 'q0': q0, 'grasp_normal': [0.0, -1.0, 0.0],
                       'task_axes': [0, 1]})
    return validate_scenario(sc)


def test_three_arms_build_and_step():
    w = TransportWorld(three_arm_scenario())
    try:
        assert w.arm_names == ['right', 'left', 'top']
        r = w.sensors()
        np.testing.assert_allclose(r['top'].ee_position, [0.0, 0.6, 0.0], atol=1e-9)
        np.testing.assert_allclose(w.ground_truth()['force_true']['top'], [0.0, -SQUEEZE, 0.0], atol=1e-9)
        for _ in range(50):
            w.step({a: w.hold_command(a) for a in w.arm_names})
        assert w.t == pytest.approx(0.05)
        assert all(np.all(np.isfinite(x.q)) for x in w.sensors().values())
        assert set(w.ground_truth()['released']) == {'right', 'left', 'top'}
    finally:
        w.close()


def _bad(mutate):
    sc = scenario().mapping()
    mutate(sc)
    return sc


@pytest.mark.parametrize('mutate, match', [
    (lambda s: s['plant'].update(frition=1.0), r'plant\.frition: unknown key'),
    (lambda s: s['plant'].update(engine='mujoco'), 'plant.engine'),
    (lambda s: s['plant'].update(gravity=[0.0, -9.81]), r'plant\.gravity: expected 3 numbers, got 2'),
    (lambda s: s['plant'].update(force_noise_std=-0.1), r'plant\.force_noise_std: input should be greater than or equal to 0'),
    (lambda s: s['object'].update(stiffness=-500.0), r'object\.stiffness: input should be greater than 0'),
    (lambda s: s['object'].update(mass=0.0), r'object\.mass: input should be greater than 0'),
    (lambda s: s['object'].update(colour='red'), r'object\.colour: unknown key'),
    (lambda s: s['object'].update(initial_squeeze_N=[2.0, 2.0, 2.0]), '3 entries for 2 arms'),
    (lambda s: s['object'].update(initial_squeeze_N=-1.0), r'object\.initial_squeeze_N: input should be greater than or equal to 0'),
    (lambda s: s['object'].update(position=[0.0, 0.9, 0.0]), 'from the centroid'),
    (lambda s: s['object'].update(position=[0.3, 0.5, 0.0]), 'inner side of arm 0'),
    (lambda s: s['arms'][0].update(q0=[1.0, 1.0]), r'arms\[0\]\.q0: expected 3 numbers'),
    (lambda s: s['arms'][1].update(grasp_normal=[0.0, 0.0, 0.0]), 'non-zero'),
    (lambda s: s['arms'][1].update(robot='nosuchbot'), "unknown robot 'nosuchbot'"),
    (lambda s: s['arms'][1].update(base_xyz=[0.0, 0.0]), r'arms\[1\]\.base_xyz: expected 3 numbers, got 2'),
    (lambda s: s['arms'][1].update(name='right'), 'used twice'),
    (lambda s: s['arms'][1].update(gripper=True), r'arms\[1\]\.gripper: unknown key'),
    (lambda s: s['arms'][1].update(task_axes=[0, 5]), 'task_axes'),
    (lambda s: s['arms'].pop(), r'arms: expected at least 2 items, got 1'),
    (lambda s: s['arms'][0].pop('q0'), r'arms\[0\]\.q0: missing'),
])
def test_bad_scenarios_are_rejected_with_a_clear_message(mutate, match):
    with pytest.raises(ScenarioError, match=match):
        TransportWorld(validate_scenario(_bad(mutate)))


def test_bad_commands_are_rejected_before_integration():
    w = TransportWorld(scenario())
    try:
        q = w.sensors()['right'].q
        good = zero(w)
        for bad, match in [({**good, 'right': np.array([0.0, np.nan, 0.0])}, 'not finite'),
                           ({**good, 'left': np.zeros(2)}, 'has 2 entries, expected 3'),
                           ({'right': np.zeros(3)}, 'missing'),
                           ({**good, 'top': np.zeros(3)}, 'unknown'),
                           ({**good, 'right': ['a', 'b', 'c']}, 'not a vector')]:
            with pytest.raises(ValueError, match=match):
                w.step(bad)
        assert w.t == 0.0
        np.testing.assert_array_equal(w.sensors()['right'].q, q)
    finally:
        w.close()


def _run(sc, n=30):
    w = TransportWorld(sc)
    try:
        out = []
        for k in range(n):
            w.step({a: 0.3 * math.sin(0.1 * k) * np.ones(3) for a in w.arm_names})
            r = w.sensors()
            out.append(np.concatenate([np.concatenate([x.q, x.dq, x.force, x.ee_position]) for x in r.values()]))
        return np.array(out)
    finally:
        w.close()


def test_same_seed_same_readings():
    a, b = _run(scenario()), _run(scenario())
    np.testing.assert_array_equal(a, b)
    c = _run(scenario('seed=8'))
    assert not np.array_equal(a, c)      # the force noise differs


@pytest.mark.parametrize('engine', ['pybullet', 'rigid'])
def test_render_has_the_arms_and_object(engine, tmp_path):
    w = TransportWorld(scenario('plant.engine=' + engine))
    try:
        img = w.render(160, 120)
        assert img.shape == (120, 160, 3) and img.dtype == np.uint8
        background = img[0, 0]
        assert np.mean(np.any(img != background, axis=2)) > 0.01
        # the object box is orange (0.9, 0.6, 0.1): some strongly orange pixels
        r, g, b = (img[..., i].astype(int) for i in range(3))
        assert np.sum((r > 150) & (g > 80) & (b < 80)) > 5
        path = save_snapshot(w, tmp_path / 'snap.png', 160, 120)
        assert (tmp_path / 'snap.png').stat().st_size > 100 and path.endswith('snap.png')
    finally:
        w.close()


def test_gui_without_display_warns_and_runs_headless(monkeypatch):
    """plant.gui: true with no display: a RuntimeWarning naming DISPLAY, then the DIRECT client."""
    monkeypatch.delenv('DISPLAY', raising=False)
    monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
    with pytest.warns(RuntimeWarning, match='no display'):
        w = TransportWorld(scenario('plant.gui=true'))
    try:
        assert w.plant.gui is False
        w.step(zero(w))
        assert w.render(80, 60).shape == (60, 80, 3)
    finally:
        w.close()
    with pytest.raises(ScenarioError, match=r'plant\.gui: expected true or false'):
        TransportWorld(scenario('plant.gui=yes please'))
    with pytest.raises(ScenarioError, match=r'plant\.gui: needs engine pybullet'):
        TransportWorld(scenario('plant.gui=true', 'plant.engine=rigid'))
