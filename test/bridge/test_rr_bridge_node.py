"""The bridge node alone against the test robot: the sensor contract (one stamp, wall clock, joint
state last), (4.30) forces on the wire, and bad position commands rejected, counted, never written.

Waits are for a number of samples or a state, with generous timeouts, never for a fixed count per
wall-clock interval: the verdicts do not depend on the machine's speed or load."""

import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import array_msg, time_ns

from conftest import PLANAR_Q0, port_for, wait_for


def test_bridge_node_publishes_the_plant_contract_and_rejects_bad_commands(test_robot_factory, ros):
    from coop_teleop_hardware.rr_bridge_node import RRBridgeNode
    robot = test_robot_factory(port_for(7), PLANAR_Q0)
    # stale_timeout_s 2 s: a loaded machine that delays the robot's replies by a quarter second is not an
    # outage here (an outage re-arms the command watch, tested with the transport graph)
    overrides = [f'hardware.arms.{a}.url={robot.url(a)}' for a in PLANAR_Q0] + ['hardware.force.noise_std_N=0.0',
                                                                              'hardware.stale_timeout_s=2.0']
    node = RRBridgeNode(context=ros.context, parameter_overrides=[
        Parameter('scenario_file', Parameter.Type.STRING, 'transport_rr_planar'),
        Parameter('scenario_overrides', Parameter.Type.STRING_ARRAY, overrides),
        Parameter('stats_period_s', Parameter.Type.DOUBLE, 0.0)])
    probe = rclpy.create_node('probe', context=ros.context)
    seen = []                                     # (kind, arm, stamp ns, payload) in arrival order
    for a in PLANAR_Q0:
        probe.create_subscription(JointState, topics.arm_topic(a, 'joint_states'), lambda m, a=a: seen.append(
            ('js', a, time_ns(m.header.stamp), np.array(m.position))), topics.CONTROL_QOS)
        probe.create_subscription(WrenchStamped, topics.arm_topic(a, 'wrench'), lambda m, a=a: seen.append(
            ('f', a, time_ns(m.header.stamp), np.array([m.wrench.force.x, m.wrench.force.y]))),
            topics.CONTROL_QOS)
        probe.create_subscription(PointStamped, topics.arm_topic(a, 'ee_position'), lambda m, a=a: seen.append(
            ('p', a, time_ns(m.header.stamp), np.array([m.point.x, m.point.y]))), topics.CONTROL_QOS)
    pub = {a: probe.create_publisher(Float64MultiArray, topics.arm_topic(a, 'position_command'),
                                     topics.PUBLISH_QOS) for a in PLANAR_Q0}
    ros.add(node, probe)

    def spin_until(cond, timeout=30.0):
        return ros.spin_until(cond, timeout, step=0.01)

    def joint_states(arm=None):
        return [s for s in seen if s[0] == 'js' and (arm is None or s[1] == arm)]
    assert spin_until(lambda: all(len(joint_states(a)) >= 20 for a in PLANAR_Q0))
    bad = array_msg([math.nan, 0.0, 0.0])
    pub['right'].publish(bad)                               # non-finite
    pub['left'].publish(array_msg([1.0, 2.0]))              # wrong size
    assert spin_until(lambda: node.rejections.counts['bad_position_command'] == 2)
    n_js = len(joint_states())
    assert spin_until(lambda: len(joint_states()) >= n_js + 10)     # samples went on after the bad commands
    assert node.rejections.counts['bad_position_command'] == 2
    # the sensor contract: per stamp, every arm's three readings, the joint state after the other two
    js = joint_states()
    wall = time.time_ns()
    assert all(abs(s[2] - wall) < 10e9 for s in js)                      # wall-clock stamps, not sim time
    stamp = js[len(js) // 2][2]
    tick = [s for s in seen if s[2] == stamp]
    assert sorted((k, a) for k, a, _, _ in tick) == sorted((k, a) for k in ('js', 'f', 'p') for a in PLANAR_Q0)
    for a in PLANAR_Q0:
        kinds = [k for k, arm, _, _ in tick if arm == a]
        assert kinds.index('js') > max(kinds.index('f'), kinds.index('p'))
    # (4.30) at the initial poses: the 2 N initial squeeze, along the grasp normals
    f = {a: p for k, a, _, p in tick if k == 'f'}
    np.testing.assert_allclose(f['right'], [-2.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(f['left'], [2.0, 0.0], atol=1e-3)
    # nothing bad reached the robot: it holds its initial pose
    q = {a: p for k, a, _, p in tick if k == 'js'}
    for a in PLANAR_Q0:
        np.testing.assert_allclose(q[a], PLANAR_Q0[a], atol=1e-6)
    # a good command moves it
    target = np.asarray(PLANAR_Q0['right']) + 0.02
    for _ in range(20):
        pub['right'].publish(array_msg(target))
        ros.spin_for(0.02, step=0.01)
    assert spin_until(lambda: np.abs(joint_states('right')[-1][3] - target).max() < 2e-3)
    # no command for command_timeout_s: the samples count as held (the commands stopped above)
    assert spin_until(lambda: node.rejections.counts['missed_command'] >= 1)
    # the commanding node dies: the bridge notices (liveliness at once for a node destroyed in
    # this process; the command timeout per sample) and the robot holds the last reference
    before = node.rejections.counts['missed_command']
    probe.destroy_node()
    ros.spin_for(2 * node.command_timeout_s, step=0.01)          # no command can come any more: the last one is older than that
    held_before, samples_before = node.held_samples, node.samples
    assert spin_until(lambda: node.samples >= samples_before + 20)
    assert any(label == 'position_command/right' and n == 0 for _, label, n in node.peers.events)
    # every sample since then was held, and there were missed-command reports
    assert node.held_samples - held_before == node.samples - samples_before, node.stats()
    assert node.rejections.counts['missed_command'] > before
    q_now = node.bridge.snapshot()['right'].q
    np.testing.assert_allclose(q_now, target, atol=2e-3)
    node.destroy_node()


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in open(f'/proc/{pid}/task/{pid}/children').read().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        return open(f'/proc/{pid}/stat').read().split(')')[-1].split()[0] != 'Z'
    except OSError:
        return False


@pytest.mark.parametrize('how', ['SIGINT', 'SIGTERM', 'SIGKILL'])
def test_the_loop_process_holds_the_arms_and_ends_with_the_node(test_robot_factory, tmp_path, how):
    """rr_bridge_node as its own process: on SIGINT and SIGTERM it ends, its loop process writes the
    hold reference and ends with it; when the node is killed outright, the loop process notices that its
    node is gone, holds the arms and ends too."""
    import RobotRaconteur as RR
    robot = test_robot_factory(port_for(7), PLANAR_Q0)
    overrides = ','.join(f"'hardware.arms.{a}.url={robot.url(a)}'" for a in PLANAR_Q0)
    log = open(tmp_path / 'bridge.log', 'w+')
    node = subprocess.Popen([sys.executable, '-m', 'coop_teleop_hardware.rr_bridge_node', '--ros-args',
                             '-p', 'scenario_file:=transport_rr_planar', '-p', f'scenario_overrides:=[{overrides}]',
                             '-p', 'stats_period_s:=0.0'], stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        def text():
            return (tmp_path / 'bridge.log').read_text()
        assert wait_for(lambda: text().count('connected to') >= 2 or node.poll() is not None, 60.0), text()
        assert node.poll() is None, text()
        loops = [c for c in _children(node.pid) if b'spawn_main' in open(f'/proc/{c}/cmdline', 'rb').read()]
        assert len(loops) == 1, (loops, text())
        node.send_signal(getattr(signal, how))
        code = node.wait(timeout=30.0)
        assert wait_for(lambda: not _alive(loops[0]), 30.0)             # the loop process ended too
        if how != 'SIGKILL':
            assert text().count('hold reference written') == 2, text()   # one per arm, relayed by the node
        if how != 'SIGKILL':                    # a clean stop (node_support.run_node), no traceback
            assert code == 0 and 'Traceback' not in text(), text()
    finally:
        if node.poll() is None:
            node.kill()
            node.wait()
        log.close()
    rr = RR.RobotRaconteurNode()
    rr.Init()
    setup = RR.ClientNodeSetup(node=rr, argv=[])  # noqa: F841 - the transports live as long as it
    try:
        for a in PLANAR_Q0:                      # the arms are held where they were (no command was sent)
            c = rr.ConnectService(robot.url(a))
            np.testing.assert_allclose(np.asarray(c.DesiredRobotJointAngles), PLANAR_Q0[a], atol=1e-9)
            np.testing.assert_allclose(np.asarray(c.ActualRobotJointAngles), PLANAR_Q0[a], atol=1e-9)
    finally:
        rr.Shutdown()
