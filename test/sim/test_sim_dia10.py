"""The DIA10 3-D transport's pieces: arms, grasp, manipulability, 3R master.

The full graph run of transport_dia10 is not part of the test suite (docs/more_arms.md
has its figures and status).
"""

import math

import numpy as np
import pytest

from coop_teleop_description import load_arm, load_tree
from coop_teleop_description.arm import matrix_to_rpy
from coop_teleop_description.scenario import ScenarioError, load_scenario
from coop_teleop_master.haptic import HapticMaster, Phantom3RMaster, plane_axes
from coop_teleop_sim.transport_world import TransportWorld


@pytest.fixture(scope='module')
def scenario():
    return load_scenario('transport_dia10')


def test_arm_branches_are_the_tree_without_the_torso(scenario):
    tree = load_tree('motoman_dia10')
    B = tree.branch_base([0.0])
    rng = np.random.default_rng(3)
    for spec in scenario.arms:
        arm = load_arm(spec.robot)
        assert arm.n == 7
        # the scenario's base is the torso frame 1 at q1 = 0
        np.testing.assert_allclose(spec.base_xyz, B[:3, 3], atol=1e-12)
        np.testing.assert_allclose(spec.base_rpy, matrix_to_rpy(B[:3, :3]), atol=1e-12)
        placed = arm.placed(spec.base_xyz, spec.base_rpy)
        chain = tree.chain(spec.name)
        for _ in range(3):
            q = rng.uniform(-3, 3, 7)
            # torso held at 0: the 7-joint arm = the 8-row chain of Table D.1 with q1 = 0
            np.testing.assert_allclose(placed.ee_position(q), chain.ee_position(np.concatenate([[0.0], q])),
                                       atol=1e-12)
    with pytest.raises(ValueError, match='no branch'):
        load_arm('motoman_dia10:middle')


def test_world_grasps_the_box_with_manipulability_in_the_thesis_band(scenario):
    w = TransportWorld(scenario)
    try:
        r = w.sensors()
        np.testing.assert_allclose(r['right'].ee_position, [0.55, 0.15, 1.1], atol=1e-5)
        np.testing.assert_allclose(r['left'].ee_position, [0.55, -0.15, 1.1], atol=1e-5)
        gt = w.ground_truth()
        np.testing.assert_allclose(gt['force_true']['right'], [0.0, -10.0, 0.0], atol=1e-3)
        for spec in scenario.arms:
            arm = load_arm(spec.robot).placed(spec.base_xyz, spec.base_rpy)
            wm = arm.manipulability(spec.q0)
            assert 0.1 <= wm <= 0.2, wm
            # the last link lies along the grasp normal (the hand points into the box)
            z8 = arm.frame_transforms(spec.q0)[-1, :3, 2]
            np.testing.assert_allclose(z8, spec.grasp_normal, atol=1e-5)
        assert np.linalg.norm(w.hold_command('right')) > 10.0     # gravity acts on the arms
    finally:
        w.close()


def test_position_jacobian_matches_finite_differences():
    arm = load_arm('motoman_dia10:left').placed([0, 0, 1.337], [-math.pi / 2, 0, 0])
    q = np.random.default_rng(5).uniform(-2, 2, 7)
    J = arm.position_jacobian(q)
    h = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        np.testing.assert_allclose(J[:, i], (arm.ee_position(q + dq) - arm.ee_position(q - dq)) / (2 * h),
                                   atol=1e-8)


def test_tilted_plane_gives_a_3d_path_and_the_horizontal_one_is_unchanged():
    e1, e2 = plane_axes(np.array([0.0, 0.0, 1.0]))
    np.testing.assert_array_equal(e1, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(e2, [0.0, 1.0, 0.0])
    n = np.array([1.0, 0.0, 1.0]) / math.sqrt(2)
    e1, e2 = plane_axes(n)
    assert abs(e1 @ n) < 1e-15 and abs(e2 @ n) < 1e-15 and abs(e1 @ e2) < 1e-15
    m = HapticMaster(plane_normal=n)
    p0 = m._reference(0.0)[0]
    p8 = m._reference(8.0)[0]                      # a quarter of the 32 s circle
    assert np.all(np.abs(p8 - p0) > 0.02)          # x, y and z all move


@pytest.mark.parametrize('device', ['cartesian', 'phantom3r'])
def test_master_device_follows_the_operator_and_presses(device, scenario):
    sc = load_scenario('transport_dia10', [f'master.device={device}'])
    m = HapticMaster.from_scenario(sc)
    assert isinstance(m, Phantom3RMaster) == (device == 'phantom3r')
    vel = []
    for k in range(8000):                        # 8 s, a quarter circle
        m.step(np.zeros(3), 1e-3)
        if k > 2000:
            p_ref, v_ref = m._reference(m.t)
            _, v, f_h = m.outputs()
            assert np.linalg.norm(m.position - p_ref) < 1e-3
            vel.append(v)
    assert f_h == pytest.approx(20.0, rel=0.02)   # pressing with the operator's 20 N
    vel = np.array(vel)
    assert np.all(np.ptp(vel, axis=0) > 0.005)    # the sent velocity is 3-D
    np.testing.assert_allclose(vel @ m.normal, 0.0, atol=1e-12)   # and in the plane
    if device == 'phantom3r':
        assert m.manipulability() > 1e-3          # away from the device's singularities
        # the reflected force is felt through the joints: pushes the handle out of the plane
        p0 = m.position
        for _ in range(50):
            m.step(m.reflect(np.array([30.0, 0, 0])), 1e-3)
        assert (m.position - p0) @ m.normal > 0


def test_bad_master_device_is_rejected():
    with pytest.raises(ScenarioError, match='master.device'):
        HapticMaster.from_scenario(load_scenario('transport_dia10', ['master.device=omni']))


def test_dia10_transport_settles_in_the_ros_free_loop(monkeypatch):
    """4 s of transport_dia10 in the ROS-free loop (floor.py: the graph's very objects in one
    loop, bit-identical to the in-process graph).  Bounds, from a measured 10 s graph run
    (after 2 s: velocity error RMS 1-1.8 mm/s of the 18 mm/s desired, force error at the
    0.1 N noise floor, ‖ε‖ < 1 mm): contacts never open, the true contact forces
    reach f_g d_i + (m_o/2)(-g) (Fig. 2.3: each hand carries half of the 98 N), the box
    follows the delayed master velocity in 3-D, manipulability stays in 0.1-0.2, and the
    tanks create no energy."""
    import coop_teleop_sim.transport_world as tw
    from coop_teleop_bringup import analysis
    from coop_teleop_bringup.floor import run_floor
    sc = load_scenario('transport_dia10', ['duration_s=4.0'])
    samples = []
    step = tw.TransportWorld.step

    def recording_step(self, commands):
        step(self, commands)
        gt = self.ground_truth()
        samples.append((self.t, gt['object_velocity'].copy(), min(gt['normal_deformation'].values()),
                        gt['force_true']['right'].copy(), gt['force_true']['left'].copy()))
    monkeypatch.setattr(tw.TransportWorld, 'step', recording_step)
    out = run_floor(sc)
    t = np.array([s[0] for s in samples])
    v = np.array([s[1] for s in samples])
    assert min(s[2] for s in samples) > 0.0                      # never released
    late = t >= 2.5
    weight_share = 0.5 * 10.0 * np.array([0.0, 0.0, 9.81])
    for k, d in ((3, [0.0, -1.0, 0.0]), (4, [0.0, 1.0, 0.0])):
        f = np.array([s[k] for s in samples])[late]
        f_d = 20.0 * np.array(d) + weight_share
        assert np.sqrt(np.mean(np.sum((f - f_d) ** 2, axis=1))) < 2.0
    ms = np.asarray(out['master_state'])                          # t, p(3), v(3), ...
    delayed = np.searchsorted(np.round(ms[:, 0], 9), np.round(t[late] - 0.051, 9))
    v_ref = ms[delayed, 4:7]
    speed = np.linalg.norm(v_ref, axis=1).mean()
    assert speed > 0.015 and np.all(np.ptp(v_ref, axis=0) > 1e-3)  # a 3-D path
    assert np.sqrt(np.mean(np.sum((v[late] - v_ref) ** 2, axis=1))) < 0.15 * speed
    for spec in sc.arms:
        arm = load_arm(spec.robot).placed(spec.base_xyz, spec.base_rpy)
        q = np.asarray(out['joints'][spec.name])[::100, 1:8]
        w = [arm.manipulability(qk) for qk in q]
        assert 0.1 <= min(w) and max(w) <= 0.2
    p = analysis.passivity(np.asarray(out['tank_master']), np.asarray(out['tank_slave']))
    assert p['max_created_J'] <= 1e-9
