"""The single-master/two-slave transport (thesis 4.1.4) through the real node graph.

Shortened runs in one process on sim time: the graph equals the ROS-free loop,
the grasp holds, the energy balance holds, every safe-state change is on /diagnostics,
the clutch and the run-time parameters work through ROS (a service and the parameter
services); the settling is judged on the loop the graph equals.
The full 80 s figures are in docs/results.md.
"""

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool

from coop_teleop_bringup.floor import run_floor
from coop_teleop_bringup.runner import run
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import time_ns

DESIRED_SPEED = 0.1 * np.pi / 16


def csv(path):
    return np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)


def test_graph_in_one_process_equals_the_ros_free_loop(transport_base_run):
    out, summary = transport_base_run
    floor = run_floor(load_scenario('transport_base', summary['scenario_overrides']))
    assert summary['plant']['ticks'] == 1000
    for side in ('master', 'slave'):
        np.testing.assert_array_equal(csv(out / f'timeseries/tank_{side}.csv'), floor[f'tank_{side}'])
    for arm in ('right', 'left'):
        np.testing.assert_array_equal(csv(out / f'timeseries/arm_{arm}_joints.csv'), floor['joints'][arm])


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
    """2.2 s through the graph: past the controllers' resume ramp (it ends at 2.05 s), so the bag
    holds every safe-state transition of a start."""
    out = tmp_path_factory.mktemp('transport')
    summary = run('transport_base', out, ['duration_s=2.2'], progress=False, plots=False, bag=True, snapshots=False)
    return out, summary


@pytest.fixture(scope='module')
def settle_run(tmp_path_factory):
    """4 s on the ROS-free loop the graph equals (the same results folder), judged from 3 s on."""
    out = tmp_path_factory.mktemp('transport_settle')
    summary = run('transport_base', out, ['duration_s=4'], progress=False, plots=False, bag=False, snapshots=False,
                  engine='floor')
    return out, summary


def test_short_transport_keeps_the_grasp_and_the_energy_balance(short_run):
    out, s = short_run
    m, p = s['metrics'], s['passivity']
    assert not m['contact_released'] and m['min_contact_deformation_m'] > 0.0
    assert p['max_created_J'] <= 1e-9
    assert min(p['min_tank_level_J'].values()) >= 0.0
    assert p['energy_received_J']['slave'] <= p['energy_sent_J']['master'] + 1e-12
    assert s['plant']['missed_ticks'] == 0
    for key in ('object_velocity_error_rms', 'grasp_force_error_rms', 'prediction_error_max'):
        assert set(m[key]) == {'first_5s', 'last_20s'}


def test_short_transport_settles(settle_run):
    """From 3 s on: force and velocity errors near the noise floor (0.1 N sensor noise). Measured
    (tools/transport_settling.py): force error RMS 0.15 N per arm (3.8 N over the first 0.5 s),
    velocity error RMS 0.95 mm/s = 4.8 % of the desired speed."""
    out, s = settle_run
    assert s['engine'] == 'floor'
    for arm in ('right', 'left'):
        d = csv(out / f'timeseries/arm_{arm}_diagnostics.csv')
        t = d[:, 0]
        late = t >= 3.0
        f_tilde = np.linalg.norm(d[:, 6:8], axis=1)           # blocks: sigma 3, eps 2, f_tilde 2, f_tilde_f 2, ...
        assert np.sqrt(np.mean(f_tilde[late] ** 2)) < 1.0     # 10 % of the 10 N grasp
        assert f_tilde[t <= 1.0].max() > 3 * np.sqrt(np.mean(f_tilde[late] ** 2))   # there was a transient
    obj = csv(out / 'timeseries/object.csv')
    d = csv(out / 'timeseries/arm_right_diagnostics.csv')
    late = d[:, 0] >= 3.0
    rows = np.searchsorted(np.round(obj[:, 0], 9), np.round(d[late, 0], 9))
    v_err = obj[rows][:, 4:6] - d[late, 10:12]                     # plant truth - desired (pdot_o_d block)
    assert np.sqrt(np.mean(np.sum(v_err ** 2, axis=1))) < 0.1 * DESIRED_SPEED


class Operator(Node):
    """Works the clutch and the run-time parameters through ROS at given sim times."""

    def __init__(self, context):
        super().__init__('test_operator', context=context)
        self.clutch = self.create_client(SetBool, topics.MASTER_CLUTCH)
        self.master_params = AsyncParameterClient(self, 'master')
        self.arm_params = AsyncParameterClient(self, 'arm_controller_right')
        self.results = {}
        self.create_subscription(Clock, topics.CLOCK, self.on_clock, topics.CONTROL_QOS)
        self.done = set()

    def once(self, key, t, now, fn):
        if now >= t and key not in self.done:
            self.done.add(key)
            self.results[key] = fn()

    def on_clock(self, msg):
        now = time_ns(msg.clock) * 1e-9
        self.once('open', 1.0, now, lambda: self.clutch.call_async(SetBool.Request(data=False)))
        self.once('close', 2.5, now, lambda: self.clutch.call_async(SetBool.Request(data=True)))
        self.once('bad_beta', 0.5, now, lambda: self.master_params.set_parameters(
            [Parameter('tank.beta', Parameter.Type.DOUBLE, 2.0)]))
        self.once('good_ed', 0.5, now, lambda: self.master_params.set_parameters(
            [Parameter('tank.desired_J', Parameter.Type.DOUBLE, 1.5)]))
        self.once('bad_kv', 0.5, now, lambda: self.arm_params.set_parameters(
            [Parameter('gains.K_v', Parameter.Type.DOUBLE, -1.0)]))


def test_clutch_holds_the_slaves_and_re_engages_without_a_jump_and_parameters_are_validated(tmp_path):
    ops = []

    def extra(context):
        ops.append(Operator(context))
        return ops

    # 3 s: the clutch closes at 2.5 s and the slaves re-engage 50 ms later, when a jump would show
    summary = run('transport_base', tmp_path, ['duration_s=3'], progress=False, plots=False, bag=False,
                  extra_nodes=extra)
    op = ops[0]
    for key in ('open', 'close', 'bad_beta', 'good_ed', 'bad_kv'):
        assert op.results[key].done(), key
    assert op.results['open'].result().success and op.results['close'].result().success
    assert not op.results['bad_beta'].result().results[0].successful
    assert op.results['good_ed'].result().results[0].successful
    assert not op.results['bad_kv'].result().results[0].successful
    tank = csv(tmp_path / 'timeseries/tank_master.csv')
    assert tank.shape[0] == 3000                                  # the tank kept running every tick
    d = csv(tmp_path / 'timeseries/arm_right_diagnostics.csv')
    t, v_d, f_d = d[:, 0], d[:, 10:12], d[:, 12:14]               # pdot_o_d and f_d blocks
    held = (t > 1.1) & (t < 2.5)                                  # after the 50 ms of delay
    assert np.abs(v_d[held]).max() == 0.0                         # slaves told to hold still
    assert np.ptp(f_d[held, 0]) < 1e-9                            # and to keep squeezing as before
    steps = np.abs(np.diff(v_d, axis=0)).max(axis=1)
    assert steps[t[1:] > 2.5].max() < 1e-4                        # re-engaging blends in: no jump
    assert not summary['metrics']['contact_released']
    assert summary['passivity']['max_created_J'] <= 1e-9


def test_every_safe_state_change_is_on_diagnostics_and_in_the_bag(short_run):
    """Each arm controller waits for the first master command, blends its velocity in over
    resume_ramp_s (2 s) and then runs, and the plant's arms go from waiting to running at the
    first tick: each transition is published once on /diagnostics
    (diagnostic_msgs/DiagnosticArray) and recorded, readable by rosbags alone."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    out, _ = short_run
    store = get_typestore(Stores.ROS2_JAZZY)
    seen = {}
    with Reader(out / 'bag') as reader:
        conns = [c for c in reader.connections if c.topic == topics.DIAGNOSTICS]
        assert conns and conns[0].msgtype == 'diagnostic_msgs/msg/DiagnosticArray'
        for conn, _, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            for st in msg.status:
                kv = {v.key: v.value for v in st.values}
                seen.setdefault(st.hardware_id, []).append((kv['previous'], kv['state'], float(kv['t_s']), st.level))
    for arm in ('right', 'left'):
        tr = seen[f'arm_controller_{arm}']
        assert [(a, b) for a, b, _, _ in tr] == [('waiting', 'blending'), ('blending', 'running')]
        (_, _, t_blend, warn), (_, _, t_run, ok) = tr
        assert warn == 1 and ok == 0                                    # WARN while blending, OK running
        assert 2.0 - 0.01 <= t_run - t_blend <= 2.0 + 0.01              # resume_ramp_s, to a few ticks
    for arm in ('right', 'left'):                                        # the plant commanded every tick
        assert [(a, b, t) for a, b, t, _ in seen[f'plant/{arm}']] == [('waiting', 'running', 0.0)]
    assert 'slave_tank' not in seen and 'master' not in seen            # they never left RUNNING
