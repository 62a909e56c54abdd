"""Master node: the haptic master side with its energy tank (thesis 2.2.1, 2.4).

Each sample it meters the work its last saturated command did on the device
(2.10), books the level controller's harvest, exchanges energy with the slave
tank (2.12)/(2.13), saturates the reflected force (2.15)-(2.17), adds the
level-controller damping (2.14)/(2.18), publishes the master's motion and
desired grasp force towards the slaves, and advances the device model.

Trigger: in lockstep with a relay the node runs on ``lockstep/relay_done``
(after the relay delivered everything due now); without a relay, set
``trigger_topic`` to ``/clock``.
"""

from __future__ import annotations

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, UInt8MultiArray

from coop_teleop_channel.tank_port import EnergyPacketError, TankPort
from coop_teleop_description.scenario import load_scenario, section
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import (BadMessage, array_msg, bytes_from_msg, bytes_msg, force_from_msg,
                                      pose_msg, time_ns, twist_msg, wrench_msg)
from coop_teleop_msgs.node_support import RejectionCounter, declare_scenario_parameters


def build_master_model(scenario: dict):
    """The master model a scenario asks for (operator + device)."""
    if scenario['kind'] == 'onedof':
        from .onedof import OneDofMaster
        return OneDofMaster.from_dict(section(scenario, 'master'))
    from .haptic import HapticMaster
    return HapticMaster.from_scenario(scenario)


class MasterNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('master', **kwargs)
        path, overrides = declare_scenario_parameters(self)
        self.scenario = load_scenario(path, overrides)
        trigger = self.declare_parameter('trigger_topic', topics.RELAY_DONE).value
        self.dt = float(self.scenario['dt_s'])
        self.model = build_master_model(self.scenario)
        self.port = TankPort.for_side(self.scenario, 'master')
        self.rejections = RejectionCounter(self)
        n = self.model.position.size
        self._f_env = np.zeros(3)
        self._f_star = np.zeros(n)        # saturated reflected force held over the last sample
        self._f_lc = np.zeros(n)          # level-controller force held over the last sample
        self._p_prev = self.model.position.copy()
        self._last_t = -1

        q = topics.CONTROL_QOS
        self.pub_pose = self.create_publisher(PoseStamped, topics.channel_topic(topics.MASTER_TX, 'pose'), q)
        self.pub_twist = self.create_publisher(TwistStamped, topics.channel_topic(topics.MASTER_TX, 'twist'), q)
        self.pub_grasp = self.create_publisher(WrenchStamped, topics.channel_topic(topics.MASTER_TX, 'grasp_force'), q)
        self.pub_energy = self.create_publisher(UInt8MultiArray, topics.channel_topic(topics.MASTER_TX, 'energy'), q)
        self.pub_tank = self.create_publisher(Float64MultiArray, topics.tank_topic('master'), topics.TELEMETRY_QOS)
        self.pub_state = self.create_publisher(Float64MultiArray, topics.MASTER_STATE, topics.TELEMETRY_QOS)
        self.create_subscription(WrenchStamped, topics.channel_topic(topics.MASTER_RX, 'reflected_force'),
                                 self._on_reflected, q)
        self.create_subscription(UInt8MultiArray, topics.channel_topic(topics.MASTER_RX, 'energy'),
                                 self._on_energy, q)
        self.create_subscription(Clock, trigger, self._on_tick, topics.CLOCK_QOS)

    def _on_reflected(self, msg: WrenchStamped) -> None:
        try:
            self._f_env = force_from_msg(msg)
        except BadMessage as exc:
            self.rejections.reject('bad_reflected_force', str(exc))

    def _on_energy(self, msg: UInt8MultiArray) -> None:
        try:
            self.port.receive(bytes_from_msg(msg))
        except EnergyPacketError as exc:
            self.rejections.reject(f'energy_{exc.reason}', str(exc))

    def _on_tick(self, msg: Clock) -> None:
        t = time_ns(msg.clock)
        if t <= self._last_t:
            return  # repeated tick
        self._last_t = t
        model, tank = self.model, self.port.tank
        p, v = model.position, model.velocity
        dp = p - self._p_prev
        self._p_prev = p.copy()
        metered = tank.meter(self._f_star, dp)                 # (2.10)
        harvested = -tank.meter(self._f_lc, dp)                # energy the LC took from the operator
        packet = self.port.tick(t, metered, harvested)         # (2.12), (2.13)
        if packet is not None:
            self.pub_energy.publish(bytes_msg(packet))
        f_cmd = model.reflect(self._f_env)                     # transparency layer, e.g. (2.6)/(4.19a)
        self._f_star = tank.saturate(f_cmd, v, self.dt)         # (2.15)-(2.17)
        self._f_lc = tank.level_controller(v)                  # (2.14)
        position, velocity, grasp = model.outputs()              # what the slaves are sent
        self.pub_pose.publish(pose_msg(position, t))
        self.pub_twist.publish(twist_msg(velocity, t))
        self.pub_grasp.publish(wrench_msg([grasp, 0.0, 0.0], t))
        self.pub_tank.publish(array_msg(self.port.telemetry(t)))
        self.pub_state.publish(array_msg(np.concatenate([[t * 1e-9], p, v, f_cmd, self._f_star, self._f_lc])))
        model.step(self._f_star + self._f_lc, self.dt)        # (2.18): tau*_m = tau^_m* + tau_LC


def main(args=None) -> None:
    rclpy.init(args=args)
    node = MasterNode()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
