"""Arm controller node: one per slave arm, the transparency layer on the slave side.

Runs once per tick, when the joint state, contact force and end-effector
position of that tick have all arrived (in any order): reads them and the
newest master command delivered by the channel, calls
the ROS-free controller of :mod:`coop_teleop_slave.arm_control`, and publishes
the requested torque stamped with the tick: the part the slave tank meters and
saturates, and the gravity compensation that passes it (Remark 4).

Run-time parameters of the transport controller (validated):
``gains.K_v``, ``gains.lambda_k``, ``gains.K_d``, ``velocity_scale``,
``grasp_scale``, ``max_velocity``, ``max_grasp_force_N``.

Bad input (non-finite or mis-sized messages) is rejected and counted; the
controller keeps the last good value and never publishes a non-finite torque.

Position-controlled arms (``controller.mode: velocity``, the hardware bridge): the
node publishes ``position_request`` [sec, nanosec, q_ref (n), qdot_ref (n)] of the kinematic
control (Table 3.1, Theorem 2) instead of ``effort_request``; the slave tank meters it.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, UInt8MultiArray

from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import (BadMessage, array_msg, force_from_msg, joints_from_msg, linear_from_twist,
                                      position_from_point, position_from_pose, time_ns)
from coop_teleop_runtime.lockstep import DeliveryGate
from coop_teleop_runtime.node_support import (PeerWatch, RejectionCounter, announce_ready_when_matched,
                                           declare_runtime_parameters, declare_scenario_parameters, guard_untrusted,
                                           guarded_subscription, report_safe_states, run_node)

from .arm_control import ArmController, MasterCommand, build_arm_controller
from .request_wire import TOPIC, request_msg


class ArmControllerNode(Node):
    def __init__(self, arm: str | None = None, **kwargs) -> None:
        super().__init__(f'arm_controller_{arm}' if arm else 'arm_controller', **kwargs)
        path, overrides = declare_scenario_parameters(self)
        self.arm = self.declare_parameter('arm', arm or '').value
        if not self.arm:
            raise SystemExit('arm_controller_node: parameter arm is required (-p arm:=<name>)')
        self.scenario = load_scenario(path, overrides)
        self.controller: ArmController = build_arm_controller(self.scenario, self.arm)
        self.n = self.controller.n
        self.rejections = RejectionCounter(self)
        declare_runtime_parameters(self, self.controller, descriptions=self.controller.RUNTIME)
        self.command = MasterCommand()
        self._force = (-1, np.zeros(3))        # (stamp, f_i) of the newest good reading
        self._ee = (-1, None)                   # (stamp, p_i)
        self._joints = (-1, None, None)         # (stamp, q, qdot)
        self._last_t = -1
        q = topics.CONTROL_QOS
        a = self.arm
        self.pub_request = self.create_publisher(
            Float64MultiArray, topics.arm_topic(a, TOPIC[self.controller.request_type]), topics.PUBLISH_QOS)
        self.pub_diag = self.create_publisher(Float64MultiArray, topics.arm_topic(a, 'diagnostics'),
                                              topics.PUBLISH_QOS)
        self.create_subscription(WrenchStamped, topics.arm_topic(a, 'wrench'), self._on_wrench, q)
        self.create_subscription(PointStamped, topics.arm_topic(a, 'ee_position'), self._on_ee, q)
        # master commands: guarded when security.allowed_publishers names their topic
        commands = {name: topics.channel_topic(topics.SLAVE_RX, name) for name in ('pose', 'twist', 'grasp_force')}
        self.gate = DeliveryGate(self, list(commands.values()), self._maybe_step,
                                 bool(self.get_parameter('use_sim_time').value), self.rejections)
        for name, handler in (('pose', self._on_pose), ('twist', self._on_twist), ('grasp_force', self._on_grasp)):
            guarded_subscription(self, self.scenario, topics.type_of(commands[name]), commands[name],
                                 lambda raw, c=commands[name], h=handler: h(self.gate.take(c, raw)), q, raw=True)
        # the master's own energy stream (not the relay's copy, and only ~100 Hz): only to notice
        # that the master is gone
        self.peers = PeerWatch(self, on_change=self._on_peer)
        self.peers.probe('master', topics.channel_topic(topics.MASTER_TX, 'energy'), UInt8MultiArray)
        self.create_subscription(JointState, topics.arm_topic(a, 'joint_states'), self._on_joints, q)
        if self.controller.state is not None:
            report_safe_states(self, self.controller.state)
        announce_ready_when_matched(self, f'arm_{self.arm}', self.scenario)

    def _on_peer(self, label: str, alive: bool) -> None:
        if not alive:
            self.controller.master_lost(self.command)      # hold: the velocity command falls to zero

    # ------------------------------------------------------------------ inputs
    def _guard(self, reason: str, fn, msg):
        try:
            return fn(msg)
        except BadMessage as exc:
            self.rejections.reject(reason, str(exc))
            return None

    def _on_wrench(self, msg: WrenchStamped) -> None:
        f = self._guard('bad_wrench', force_from_msg, msg)
        if f is not None:
            self._force = (time_ns(msg.header.stamp), f)
            self._maybe_step()

    def _on_ee(self, msg: PointStamped) -> None:
        p = self._guard('bad_ee_position', position_from_point, msg)
        if p is not None:
            self._ee = (time_ns(msg.header.stamp), p)
            self._maybe_step()

    def _on_pose(self, msg: PoseStamped) -> None:
        p = self._guard('bad_master_pose', position_from_pose, msg)
        if p is not None:
            self.command.update('position', p, time_ns(msg.header.stamp))

    def _on_twist(self, msg: TwistStamped) -> None:
        v = self._guard('bad_master_twist', linear_from_twist, msg)
        if v is not None:
            self.command.update('velocity', v, time_ns(msg.header.stamp))

    def _on_grasp(self, msg: WrenchStamped) -> None:
        f = self._guard('bad_grasp_force', force_from_msg, msg)
        if f is not None:
            self.command.update('grasp_force', float(f[0]), time_ns(msg.header.stamp))

    def _on_joints(self, msg: JointState) -> None:
        try:
            q, dq = joints_from_msg(msg, self.n)
        except BadMessage as exc:
            self.rejections.reject('bad_joint_state', str(exc))
            return
        self._joints = (time_ns(msg.header.stamp), q, dq)
        self._maybe_step()

    def _maybe_step(self) -> None:
        """Run once per tick, when the joint state, force and position of that tick are all in."""
        t = self._joints[0]
        if t <= self._last_t or self._force[0] != t or self._ee[0] != t \
                or not self.gate.ready(t, skip=lambda topic: guard_untrusted(self, topic)):
            return
        if self._last_t < 0 and t > topics.JOIN_AFTER_NS and self.get_parameter('use_sim_time').value:
            # a lockstep loop already running (this node was restarted): blend in, do not switch on
            if self.controller.join_running():
                self.get_logger().warning(f'joined a running loop at t = {t * 1e-9:.3f} s: '
                                          'blending the control in')
        self._last_t = t
        self.gate.ran(t)
        _, q, dq = self._joints
        try:
            request, diag = self.controller.request(t, q, dq, self._force[1], self._ee[1], self.command)
        except ValueError as exc:
            self.rejections.reject('controller_input', str(exc))
            request, diag = self.controller.hold_request(q, dq), None
        self.pub_request.publish(request_msg(t, request))
        if diag is not None:
            self.pub_diag.publish(array_msg(np.concatenate([[t * 1e-9], diag])))


def main(args=None) -> None:
    run_node(ArmControllerNode, args)


if __name__ == '__main__':
    main()
