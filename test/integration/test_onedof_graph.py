"""The 1-DOF testbed of thesis 4.1.3 through the real node graph (rclpy, Fast DDS, PyBullet).

The graph in one process is checked against the ROS-free loop of the same
cores (they must agree bit for bit: lockstep leaves nothing to timing), the
behaviour of the four cases up to settling and the high-gain pair is checked on
that loop, and the graph also runs as separate processes.
"""

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray

from coop_teleop_bringup import analysis
from coop_teleop_bringup.floor import run_floor
from coop_teleop_bringup.runner import run
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import time_ns
from coop_teleop_msgs.energy_codec import PACKET_SIZE, PACKET_SIZE_HMAC, EnergyPacket, encode

CASES = ['onedof_case1', 'onedof_case2', 'onedof_case3', 'onedof_case4']


def csv(path):
    return np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)


def floor_summary(case, overrides=()):
    scenario = load_scenario(case, list(overrides))
    fl = run_floor(scenario)
    j = fl['joints']['slave']
    series = {'slave_joints': (j[:, 0], j[:, 1:2], j[:, 2:3], j[:, 3:4]), 'master_state': fl['master_state']}
    return analysis.passivity(fl['tank_master'], fl['tank_slave']), analysis.onedof_metrics(series, scenario)


@pytest.mark.parametrize('case', ['onedof_case4', 'onedof_highgain_notanks'])
def test_graph_in_one_process_equals_the_ros_free_loop(case, tmp_path):
    overrides = ['duration_s=2.5']
    summary = run(case, tmp_path, overrides, progress=False, plots=False, bag=False)
    floor = run_floor(load_scenario(case, overrides))
    np.testing.assert_array_equal(csv(tmp_path / 'timeseries/tank_master.csv'), floor['tank_master'])
    np.testing.assert_array_equal(csv(tmp_path / 'timeseries/tank_slave.csv'), floor['tank_slave'])
    np.testing.assert_array_equal(csv(tmp_path / 'timeseries/arm_slave_joints.csv'), floor['joints']['slave'])
    assert summary['plant']['missed_ticks'] == 0
    assert summary['plant']['ticks'] == 2500


def test_same_seed_gives_identical_runs_and_another_seed_does_not(tmp_path):
    """With sensor noise and a delayed channel, the graph run of seed 3 equals the ROS-free loop of
    seed 3 bit for bit (so any two runs of one seed agree), and seed 4 gives another run."""
    noisy = ['duration_s=1.0', 'plant.force_noise_std=0.2', 'channel.master_to_slave.delay_s=0.05']
    run('onedof_case4', tmp_path, noisy + ['seed=3'], progress=False, plots=False, bag=False)
    same, other = (run_floor(load_scenario('onedof_case4', noisy + [f'seed={seed}'])) for seed in (3, 4))
    np.testing.assert_array_equal(csv(tmp_path / 'timeseries/arm_slave_joints.csv'), same['joints']['slave'])
    np.testing.assert_array_equal(csv(tmp_path / 'timeseries/tank_slave.csv'), same['tank_slave'])
    assert not np.array_equal(same['joints']['slave'], other['joints']['slave'])


@pytest.mark.parametrize('case', CASES)
def test_the_four_cases_in_process_report_the_energy_balance(case, tmp_path, request):
    """1 s through the graph with the figure and the bag: the ledger's checks hold at every tick
    (nothing created, no tank below zero, nothing received that was not sent), so a short run
    checks them as well as a long one; settling is checked on the ROS-free loop below. Case 4's
    run is the suite's shared ``onedof_case4_run`` (test_plots_bag.py redraws its figure)."""
    if case == 'onedof_case4':
        folder, summary = request.getfixturevalue('onedof_case4_run')
    else:
        folder = tmp_path
        summary = run(case, folder, ['duration_s=1'], progress=False, plots=True, bag=True)
    for key in ('scenario', 'sim_time_s', 'wall_time_s', 'real_time_factor', 'passivity', 'metrics'):
        assert key in summary
    p = summary['passivity']
    for key in ('energy_in_J', 'energy_out_J', 'tanks_final_J', 'channel_lost_J', 'max_created_J'):
        assert np.isfinite(p[key])
    if summary['tanks_enabled']:
        assert p['max_created_J'] <= 1e-9
        assert min(p['min_tank_level_J'].values()) >= 0.0
        assert p['energy_received_J']['slave'] <= p['energy_sent_J']['master'] + 1e-12
    else:
        assert p['energy_in_J'] == 0.0
    assert (folder / 'onedof.png').stat().st_size > 10_000
    assert (folder / 'bag' / 'metadata.yaml').exists()


# How long each case of Table 4.1 runs to show that it settles, measured on the ROS-free loop
# (the largest slave speed over the 5 s before t, from one 30 s run each, case 4 60 s; bound
# 1e-3 m/s): cases 1 and 3 fall below it between 21 and 22 s and are at 2.5e-5 and 3.7e-5 m/s
# at 25 s; case 2 between 27 and 28 s, 1.8e-5 at 30 s; case 4 (with tanks, the slowest) between
# 43 and 44 s, 2.6e-5 at 48 s. The tank-less cases 1 and 3 have created 2.2e-3 J by 25 s
# (bound > 1e-4).
SETTLE_S = {'onedof_case1': 25, 'onedof_case2': 30, 'onedof_case3': 25, 'onedof_case4': 48}


@pytest.mark.parametrize('case', CASES)
def test_the_cases_settle_and_tanks_keep_them_passive(case):
    """Table 4.1's cases, each for as long as it takes to settle (SETTLE_S; the scenarios run 60 s),
    on the ROS-free loop the graph equals."""
    p, m = floor_summary(case, [f'duration_s={SETTLE_S[case]}'])
    assert m['settled'], m['slave_speed_max_last_5s']          # speed < 1e-3 m/s over the last 5 s
    if load_scenario(case).tanks.enabled:
        assert p['max_created_J'] <= 1e-9
        assert min(p['min_tank_level_J'].values()) >= 0.0
    else:
        assert p['max_created_J'] > 1e-4                         # the tank-less loop does create energy


def test_high_gain_with_delay_is_unstable_without_tanks_and_settles_with_them():
    _, m_off = floor_summary('onedof_highgain_notanks', ['duration_s=30'])
    windows = m_off['slave_p2p_5s_windows_m']
    assert m_off['p2p_growing'], windows
    assert windows[-1] > 5 * windows[1]
    # with tanks: the last 5 s's largest speed falls below the bound 1e-3 m/s at 18 s and is
    # 6.6e-5 m/s at 22 s, 0.2 mm from the wall
    p_on, m_on = floor_summary('onedof_highgain_tanks', ['duration_s=22'])
    assert m_on['settled']
    assert p_on['max_created_J'] <= 1e-9
    assert abs(m_on['slave_position_final_m'] - m_on['wall_position_m']) < 0.01


class Attacker(Node):
    """Injects bad input every tick: garbage and replayed energy packets, NaN sensor readings."""

    def __init__(self, context):
        super().__init__('attacker', context=context)
        q = topics.PUBLISH_QOS
        self.energy = self.create_publisher(UInt8MultiArray, topics.channel_topic(topics.SLAVE_RX, 'energy'), q)
        self.joints = self.create_publisher(JointState, topics.arm_topic('slave', 'joint_states'), q)
        self.wrench = self.create_publisher(WrenchStamped, topics.arm_topic('slave', 'wrench'), q)
        self.create_subscription(Clock, topics.CLOCK, self.on_clock, topics.CONTROL_QOS)
        self.create_subscription(UInt8MultiArray, topics.channel_topic(topics.SLAVE_RX, 'energy'),
                                 self.on_packet, topics.CONTROL_QOS)
        self.seen = []
        self.k = 0

    def on_packet(self, msg):
        # a genuine packet (sender 1, signed with the run's key): replay it later
        if len(msg.data) in (PACKET_SIZE, PACKET_SIZE_HMAC) and msg.data[8] != 99:
            self.seen.append(bytes(msg.data))

    def on_clock(self, msg):
        self.k += 1
        t = time_ns(msg.clock)
        if self.k % 10 == 0:
            self.energy.publish(UInt8MultiArray(data=b'not an energy packet'))
            forged = encode(EnergyPacket(sender_id=99, seq=self.k, stamp_ns=t, energy_j=50.0))
            self.energy.publish(UInt8MultiArray(data=forged))
            if self.seen:
                self.energy.publish(UInt8MultiArray(data=self.seen[0]))
        if self.k % 7 == 0:
            js = JointState(name=['slave_prismatic'], position=[float('nan')], velocity=[0.0], effort=[0.0])
            js.header.stamp = msg.clock
            self.joints.publish(js)
            w = WrenchStamped()
            w.header.stamp = msg.clock
            w.wrench.force.x = float('inf')
            self.wrench.publish(w)


def test_bad_input_is_rejected_counted_and_never_reaches_a_command(tmp_path):
    """1 s of the Attacker: every check holds per message and per tick, and the slave tank
    counts (measured) 142 NaN joint states and 142 inf wrenches, 100 garbage, 100 forged and
    80 replayed energy packets."""
    attackers = []

    def extra(context):
        attackers.append(Attacker(context))
        return attackers

    summary = run('onedof_case4', tmp_path, ['duration_s=1'], progress=False, plots=False, bag=True,
                  extra_nodes=extra)
    rej = summary['rejections']
    tank = rej['slave_tank']
    assert tank.get('energy_BAD_MAGIC', 0) > 0 or tank.get('energy_TRUNCATED', 0) > 0
    assert tank.get('energy_MISSING_HMAC', 0) > 0            # the forged one: the run's packets are signed
    assert tank.get('energy_REPLAYED', 0) + tank.get('energy_STALE', 0) > 0
    assert tank.get('bad_joint_state', 0) > 0 and tank.get('bad_wrench', 0) > 0
    assert rej['arm_slave'].get('bad_joint_state', 0) > 0
    commands = csv(tmp_path / 'timeseries/arm_slave_joints.csv')[:, 3]   # the applied effort
    assert np.all(np.isfinite(commands)) and np.abs(commands).max() <= 5.0 + 1e-9   # f_ls of Table 4.1
    p = summary['passivity']
    assert p['max_created_J'] <= 1e-9
    assert p['energy_received_J']['slave'] <= p['energy_sent_J']['master'] + 1e-12


def test_separate_processes_reach_the_same_result(tmp_path):
    overrides = ['duration_s=1']
    summary = run('onedof_case4', tmp_path, overrides, processes=True, progress=False, plots=False, bag=False)
    assert all(code == 0 for code in summary['process_exit_codes'].values()), summary['process_exit_codes']
    assert summary['passivity']['max_created_J'] <= 1e-9
    floor = run_floor(load_scenario('onedof_case4', overrides))
    joints = csv(tmp_path / 'timeseries/arm_slave_joints.csv')
    assert joints.shape[0] == 1000
    # across processes DDS may deliver a relayed message one tick later: close, not identical
    assert np.abs(joints[:, 1] - floor['joints']['slave'][:, 1]).max() < 5e-3


def test_a_malformed_joint_state_on_a_recorded_topic_does_not_break_the_run(tmp_path):
    """The nodes reject it; the recorder keeps it; the analysis must still work."""

    class Sender(Node):
        def __init__(self, context):
            super().__init__('bad_sizes', context=context)
            self.pub = self.create_publisher(JointState, topics.arm_topic('slave', 'joint_states'),
                                             topics.PUBLISH_QOS)
            self.create_subscription(Clock, topics.CLOCK, self.on_clock, topics.CONTROL_QOS)
            self.k = 0

        def on_clock(self, msg):
            self.k += 1
            if self.k % 10:
                return
            js = JointState(name=['a', 'b'], position=[0.0, 0.0], velocity=[0.0], effort=[])
            js.header.stamp = msg.clock
            self.pub.publish(js)

    summary = run('onedof_case2', tmp_path, ['duration_s=0.5'], progress=False, plots=True, bag=False,
                  extra_nodes=lambda context: [Sender(context)])
    assert summary['rejections']['slave_tank'].get('bad_joint_state', 0) > 0
    assert summary['rejections']['arm_slave'].get('bad_joint_state', 0) > 0
    assert np.isfinite(summary['metrics']['slave_position_final_m'])


@pytest.mark.parametrize('with_recorder', [True, False])
def test_the_plant_waits_for_a_recorder_and_goes_on_without_one(with_recorder, ros):
    """recorder_window_ticks: with a recorder (ready report, then progress on lockstep/recorder_at)
    the plant starts and runs without counting a lag; with none it waits recorder_timeout_s for
    the ready report, counts recorder_lagging, stops waiting and finishes the run (a dead
    recorder must not freeze the world). With a recorder the timeout is the default's 10 s
    (a bound a loaded machine's discovery stays far below); without one 1 s, the wait it costs."""
    from rclpy.parameter import Parameter

    from coop_teleop_bringup.recorder import Recorder
    from coop_teleop_bringup.runner import create_graph, node_parameters
    from coop_teleop_sim.plant_node import PlantNode
    overrides = ['duration_s=0.3']
    sc = load_scenario('onedof_case4', overrides)
    nodes = create_graph(sc.source, overrides, sc, ros.context)
    nodes['plant'].destroy_node()
    nodes['plant'] = PlantNode(context=ros.context, parameter_overrides=node_parameters(sc.source, overrides, False) + [
        Parameter('recorder_window_ticks', Parameter.Type.INTEGER, 60),
        Parameter('recorder_timeout_s', Parameter.Type.DOUBLE, 10.0 if with_recorder else 1.0)])
    if with_recorder:
        nodes['recorder'] = Recorder(topics.graph_topics(['slave']), context=ros.context, parameter_overrides=[
            Parameter('use_sim_time', Parameter.Type.BOOL, True)])
    ros.add(*nodes.values())
    plant = nodes['plant']
    ros.spin_until(lambda: plant.done, timeout=120)
    assert plant.done and plant.k == 300
    lagging = plant.rejections.counts['recorder_lagging']
    if with_recorder:
        assert lagging == 0
    else:
        assert lagging == 1 and plant.recorder_window_ticks == 0 and plant.recorder_waits == 0
