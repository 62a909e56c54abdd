"""Shared slave tank node: the passivity layer in the slaves' torque path (Remark 2).

All arm controllers send their requested torques here; one tank meters the
work all arms did over the last sample, Delta E_s = sum_i tau*_i^T Delta q_i
(2.11), exchanges energy with the master tank (2.12)/(2.13), scales every
arm's request with the same k_s and limits it (2.15)-(2.17), adds each arm's
gravity compensation after the saturation (Remark 4: an empty tank leaves
the arms holding their pose), and publishes the approved commands. It is also
the slave side's sender of the reflected force f_e towards the master.

Order of publication within a tick: energy packet and reflected force first,
approved commands last, so that in lockstep the relay has the slave side's
messages of tick k before the plant moves on to k + 1.
"""

from __future__ import annotations

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, UInt8MultiArray

from coop_teleop_channel.tank_port import EnergyPacketError, TankPort
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import (BadMessage, array_from_msg, array_msg, bytes_from_msg, bytes_msg,
                                      force_from_msg, joints_from_msg, time_ns, wrench_msg)
from coop_teleop_msgs.node_support import RejectionCounter, declare_scenario_parameters

from .reflection import ForceReflection, slave_arms


class SlaveTankNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('slave_tank', **kwargs)
        path, overrides = declare_scenario_parameters(self)
        self.scenario = load_scenario(path, overrides)
        self.dt = float(self.scenario['dt_s'])
        self.arms = slave_arms(self.scenario)          # [(name, n_joints)]
        self.reflection = ForceReflection.from_scenario(self.scenario)
        self.port = TankPort.for_side(self.scenario, 'slave')
        self.rejections = RejectionCounter(self)
        self._q = {a: None for a, _ in self.arms}
        self._dq = {a: None for a, _ in self.arms}
        self._stamp = {a: -1 for a, _ in self.arms}
        self._q_prev = {a: None for a, _ in self.arms}
        self._force = {a: np.zeros(3) for a, _ in self.arms}
        self._requests: dict[str, tuple[int, np.ndarray]] = {}
        self._approved_metered = {a: np.zeros(n) for a, n in self.arms}
        self._last_t = -1
        q = topics.CONTROL_QOS
        self.pub_cmd = {}
        for a, n in self.arms:
            self.pub_cmd[a] = self.create_publisher(Float64MultiArray, topics.arm_topic(a, 'effort_command'), q)
            self.create_subscription(JointState, topics.arm_topic(a, 'joint_states'),
                                     lambda m, a=a, n=n: self._on_joints(a, n, m), q)
            self.create_subscription(WrenchStamped, topics.arm_topic(a, 'wrench'),
                                     lambda m, a=a: self._on_wrench(a, m), q)
            self.create_subscription(Float64MultiArray, topics.arm_topic(a, 'effort_request'),
                                     lambda m, a=a, n=n: self._on_request(a, n, m), q)
        self.pub_energy = self.create_publisher(UInt8MultiArray, topics.channel_topic(topics.SLAVE_TX, 'energy'), q)
        self.pub_reflected = self.create_publisher(
            WrenchStamped, topics.channel_topic(topics.SLAVE_TX, 'reflected_force'), q)
        self.pub_tank = self.create_publisher(Float64MultiArray, topics.tank_topic('slave'), topics.TELEMETRY_QOS)
        self.create_subscription(UInt8MultiArray, topics.channel_topic(topics.SLAVE_RX, 'energy'),
                                 self._on_energy, q)

    # ------------------------------------------------------------------ inputs
    def _on_joints(self, arm: str, n: int, msg: JointState) -> None:
        try:
            q, dq = joints_from_msg(msg, n)
        except BadMessage as exc:
            self.rejections.reject('bad_joint_state', f'{arm}: {exc}')
            return
        self._q[arm], self._dq[arm], self._stamp[arm] = q, dq, time_ns(msg.header.stamp)

    def _on_wrench(self, arm: str, msg: WrenchStamped) -> None:
        try:
            self._force[arm] = force_from_msg(msg)
        except BadMessage as exc:
            self.rejections.reject('bad_wrench', f'{arm}: {exc}')

    def _on_energy(self, msg: UInt8MultiArray) -> None:
        try:
            self.port.receive(bytes_from_msg(msg))
        except EnergyPacketError as exc:
            self.rejections.reject(f'energy_{exc.reason}', str(exc))

    def _on_request(self, arm: str, n: int, msg: Float64MultiArray) -> None:
        try:
            request = array_from_msg(msg, (2, n))
        except BadMessage as exc:
            self.rejections.reject('bad_effort_request', f'{arm}: {exc}')
            return
        stamp = self._stamp[arm]
        if stamp < 0 or stamp <= self._last_t or arm in self._requests:
            return   # no state yet, or a repeat for a tick already served
        self._requests[arm] = (stamp, request)
        if len(self._requests) == len(self.arms):
            self._serve(max(s for s, _ in self._requests.values()))

    # ------------------------------------------------------------------ one tick
    def _serve(self, t: int) -> None:
        self._last_t = t
        tank = self.port.tank
        metered = 0.0
        for a, _ in self.arms:
            if self._q_prev[a] is not None:
                metered += tank.meter(self._approved_metered[a], self._q[a] - self._q_prev[a])   # (2.11)
            self._q_prev[a] = self._q[a].copy()
        packet = self.port.tick(t, metered)                                                    # (2.12), (2.13)
        if packet is not None:
            self.pub_energy.publish(bytes_msg(packet))
        self.pub_reflected.publish(wrench_msg(self.reflection.force(self._force), t))
        names = [a for a, _ in self.arms]
        sizes = [n for _, n in self.arms]
        requested = np.concatenate([self._requests[a][1][0] for a in names])
        velocity = np.concatenate([self._dq[a] for a in names])
        approved = tank.saturate(requested, velocity, self.dt)                                 # (2.15)-(2.17)
        offset = 0
        for a, n in zip(names, sizes):
            part = approved[offset:offset + n]
            offset += n
            self._approved_metered[a] = part
            gravity = self._requests[a][1][1]
            self.pub_cmd[a].publish(array_msg(part + gravity))                                 # Remark 4
        self._requests = {}
        self.pub_tank.publish(array_msg(self.port.telemetry(t)))


def main(args=None) -> None:
    rclpy.init(args=args)
    node = SlaveTankNode()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
