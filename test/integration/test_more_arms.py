"""Three and four planar arms around one object, through the node graph and the ROS-free loop.

The scenarios transport_3arms / transport_4arms put N copies of transport_base's
arm evenly around the object (``arm_ring``, coop_teleop_description/formations.py),
all served by ONE slave tank. The graph of N arm controller nodes and one slave tank is
checked against the ROS-free loop of the same cores over 0.5 s (bit for bit: lockstep
leaves nothing to timing); the transport's bounds are judged on that loop (``--engine floor``,
the same results folder), in 3 s runs judged over their last 0.5 s (from 2.5 s, after the
controllers' 2 s resume ramp ends at 2.05 s). The bounds are the ones test_transport_graph.py
puts on the two-arm transport (measured on a 15 s 3-arm run: after 1 s the force error is at
the 0.1 N sensor-noise floor, RMS 0.14-0.17 N; the velocity error RMS 0.45 mm/s = 2.4 % of
the 19.6 mm/s desired speed; ‖ε‖ falls from 110 mm in the first second to < 6 mm). In the 3 s
run of 3 arms, from 2.5 s: force error RMS 0.17-0.31 N, ‖ε‖ < 0.1 mm, velocity error RMS
1.2 mm/s = 6.2 % of the desired speed, still falling from the 3.7-4.4 mm/s of the first 1.5 s
(tools/transport_settling.py prints these figures, window by window, for a run of any length).
"""

import math

import numpy as np
import pytest

from coop_teleop_bringup.floor import run_floor
from coop_teleop_bringup.runner import run
from coop_teleop_description.formations import ring_arms
from coop_teleop_description.scenario import ScenarioError, load_scenario
from coop_teleop_sim.transport_world import TransportWorld
from coop_teleop_slave.cooperative import desired_contact_forces

DESIRED_SPEED = 0.1 * np.pi / 16
SQUEEZE = 2.0                  # transport_base object.initial_squeeze_N
RUN_S, LATE_S = 3.0, 2.5       # the loop runs' length and the start of their judged window
GRAPH_S = 0.5                  # the graph runs' length (the comparison with the loop holds at every tick)


def csv(path):
    return np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)


# ---------------------------------------------------------------------------- (3.21) with N normals
@pytest.mark.parametrize('normals', [
    [[-1, 0, 0], [1, 0, 0], [0, -1, 0]],                          # right, left, top: NOT balanced
    [[-1, 0, 0], [0.5, -math.sqrt(3) / 2, 0], [0.5, math.sqrt(3) / 2, 0]],   # 120 deg ring
    [[math.cos(a), math.sin(a), 0] for a in np.linspace(0, 2 * math.pi, 8, endpoint=False)],
    [[1, 0.2, 0], [-0.3, 1, 0], [-1, -0.5, 0], [0.1, -1, 0]],     # arbitrary 4
])
def test_squeeze_of_n_normals_is_internal(normals):
    """Σ f_d = 0 in the plane without gravity, whatever the normals; with gravity and an
    acceleration Σ f_d = m_o (p̈ - g) (3.21) and each arm carries 1/N of the weight."""
    d = np.array(normals, float)
    n = len(d)
    f = desired_contact_forces(d, 10.0)
    np.testing.assert_allclose(f.sum(axis=0), 0.0, atol=1e-12)
    dn = d / np.linalg.norm(d, axis=1)[:, None]
    assert np.all(np.einsum('ij,ij->i', f, dn) > 0.0)            # every contact is pushed in
    if np.linalg.norm(dn.sum(axis=0)) < 1e-12:                   # balanced ring: exactly f_g d_i
        np.testing.assert_allclose(f, 10.0 * dn, atol=1e-12)
    g, acc, m = np.array([0, 0, -9.81]), np.array([0.1, -0.2, 0.0]), 1.5
    fg = desired_contact_forces(d, 10.0, m, acc, g)
    np.testing.assert_allclose(fg.sum(axis=0), m * (acc - g), atol=1e-12)
    np.testing.assert_allclose(fg - f, np.tile(m * (acc - g) / n, (n, 1)), atol=1e-12)


# ---------------------------------------------------------------------------- the ring and its grasp
@pytest.mark.parametrize('name, n', [('transport_3arms', 3), ('transport_4arms', 4),
                                     ('transport_4arms', 8)])
def test_ring_grasps_the_object_at_t0(name, n):
    sc = load_scenario(name, [f'arm_ring.n={n}'])
    assert [a.name for a in sc.arms] == [f'arm{i}' for i in range(n)]
    w = TransportWorld(sc)
    try:
        p_o = np.array(sc.object.position)
        gt = w.ground_truth()
        normals = []
        for i, a in enumerate(w.arm_names):
            u = np.array([math.cos(2 * math.pi * i / n), math.sin(2 * math.pi * i / n), 0.0])
            np.testing.assert_allclose(w.sensors()[a].ee_position, p_o + 0.1 * u, atol=1e-6)
            np.testing.assert_allclose(gt['force_true'][a], -SQUEEZE * u, atol=1e-6)
            assert not gt['released'][a]
            normals.append(-u)
        np.testing.assert_allclose(np.sum(normals, axis=0), 0.0, atol=1e-12)
    finally:
        w.close()


@pytest.mark.parametrize('ring, match', [
    ({'n': 1}, r'arm_ring\.n: input should be greater than or equal to 2'),
    ({'n': 3.0}, r'arm_ring\.n: expected an integer'),
    ({'n': 3, 'contact_radius_m': 0.0}, r'arm_ring\.contact_radius_m: input should be greater than 0'),
    ({'n': 3, 'names': ['a', 'b']}, r'arm_ring\.names: expected 3 distinct names'),
    ({'n': 3, 'spacing': 1}, r'arm_ring\.spacing: unknown key'),
    ({'robot': 'planar3'}, r'arm_ring\.n: missing'),
])
def test_bad_ring_is_a_clear_error(ring, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario('transport_base', ['arms=[]'] + [f'arm_ring.{k}={v!r}' if isinstance(v, str)
                                                       else f'arm_ring.{k}={v}' for k, v in ring.items()])


def test_ring_and_arms_are_exclusive():
    with pytest.raises(ScenarioError, match='either "arms" or "arm_ring"'):
        load_scenario('transport_base', ['arm_ring.n=3'])


def test_ring_of_two_is_a_mirror_symmetric_pair():
    """N = 2 (elbows alternate): arm 1 is arm 0 mirrored across the vertical plane through
    the object normal to the grasp axis (x -> 2 x_o - x), like transport_base's pair."""
    a0, a1 = ring_arms(2, [0.0, 0.5, 0.0])
    np.testing.assert_allclose(a1['base_xyz'], [-a0['base_xyz'][0], a0['base_xyz'][1], 0.0], atol=1e-12)
    np.testing.assert_allclose(a1['q0'], [math.remainder(math.pi - a0['q0'][0], 2 * math.pi), -a0['q0'][1],
                                          -a0['q0'][2]], atol=1e-9)
    np.testing.assert_allclose(a0['base_xyz'], [0.76, 0.5, 0.0], atol=1e-12)
    with pytest.raises(ScenarioError, match='out of reach'):
        ring_arms(2, [0.0, 0.5, 0.0], base_distance_m=1.2)
    with pytest.raises(ScenarioError, match='not a planar 3R arm'):
        ring_arms(2, [0.0, 0.5, 0.0], robot='motoman_dia10_right')


# ---------------------------------------------------------------------------- through the graph
@pytest.mark.parametrize('name, n', [('transport_3arms', 3), ('transport_4arms', 4)])
def test_ring_graph_in_one_process_equals_the_ros_free_loop(name, n, tmp_path):
    """N arm controller nodes and the one slave tank serving them give the loop's numbers."""
    overrides = [f'duration_s={GRAPH_S}']
    summary = run(name, tmp_path, overrides, progress=False, plots=False, bag=False, snapshots=False)
    assert len([a for a in summary['rejections'] if a.startswith('arm_')]) == n
    assert summary['plant']['missed_ticks'] == 0
    floor = run_floor(load_scenario(name, overrides))
    for side in ('master', 'slave'):
        np.testing.assert_array_equal(csv(tmp_path / f'timeseries/tank_{side}.csv'), floor[f'tank_{side}'])
    assert sorted(floor['joints']) == [f'arm{i}' for i in range(n)]
    for arm, joints in floor['joints'].items():
        assert joints.shape[0] == round(GRAPH_S * 1000)
        np.testing.assert_array_equal(csv(tmp_path / f'timeseries/arm_{arm}_joints.csv'), joints)


# ---------------------------------------------------------------------------- the transport, on the loop
@pytest.fixture(scope='module', params=['transport_3arms', 'transport_4arms'])
def ring_run(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param)
    summary = run(request.param, out, [f'duration_s={RUN_S}'], progress=False, plots=False, bag=False,
                  engine='floor')
    return out, summary


def test_ring_transport_meets_the_bounds(ring_run):
    out, s = ring_run
    n = len(load_scenario(s['scenario']).arms)
    assert s['engine'] == 'floor' and s['rejections'] == {'floor': {}}
    m, p = s['metrics'], s['passivity']
    assert not m['contact_released'] and m['min_contact_deformation_m'] > 0.0   # never released
    assert p['max_created_J'] <= 1e-9                                           # one shared slave tank
    assert min(p['min_tank_level_J'].values()) >= 0.0
    obj = csv(out / 'timeseries/object.csv')
    f_d_sum = 0.0
    for i in range(n):
        d = csv(out / f'timeseries/arm_arm{i}_diagnostics.csv')
        t = d[:, 0]
        late, first = t >= LATE_S, t <= 1.0
        # blocks (n = 3 joints, m = 2 task axes): sigma 3, eps 2, f_tilde 2, f_tilde_f 2, pdot_o_d 2, f_d 2
        eps = np.linalg.norm(d[:, 4:6], axis=1)
        f_tilde = np.linalg.norm(d[:, 6:8], axis=1)
        f_rms = np.sqrt(np.mean(f_tilde[late] ** 2))
        assert f_rms < 1.0                                        # 10 % of the 10 N grasp
        assert f_tilde[first].max() > 3 * f_rms                   # there was a transient
        assert eps[late].max() < min(0.01, 0.1 * eps[first].max())   # ε settles to a few mm
        rows = np.searchsorted(np.round(obj[:, 0], 9), np.round(t, 9))
        v_err = obj[rows][:, 4:6] - d[:, 10:12]                  # plant truth - desired (pdot_o_d block)
        v_rms = np.sqrt(np.mean(np.sum(v_err[late] ** 2, axis=1)))
        assert v_rms < 0.1 * DESIRED_SPEED                        # 6.2 % measured (3 arms)
        assert v_rms < 0.5 * np.sqrt(np.mean(np.sum(v_err[t <= 1.5] ** 2, axis=1)))   # and converging
        f_d_sum = f_d_sum + d[late, 12:14]
    np.testing.assert_allclose(f_d_sum, 0.0, atol=1e-9)          # the squeeze is internal


def test_every_run_folder_has_the_three_snapshots(ring_run):
    from matplotlib import image as mpimg
    out, s = ring_run
    imgs = []
    for label in ('start', 'middle', 'end'):
        path = out / f'snapshot_{label}.png'
        assert path.is_file(), f'{path} missing'
        img = mpimg.imread(str(path))
        assert img.shape[:2] == (480, 640)
        imgs.append(img[..., :3])
    assert sorted(s['snapshots']) == sorted(str(out / f'snapshot_{k}.png') for k in ('start', 'middle', 'end'))
    # the object moved (~20 mm/s for most of the 3 s of the run): the pictures differ
    assert np.mean(np.abs(imgs[0] - imgs[2])) > 1e-4
