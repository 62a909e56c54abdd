"""Master node: the haptic master side with its energy tank (thesis 2.2.1, 2.4).

Each sample (see :class:`~coop_teleop_master.master_side.MasterSide`) it meters
the work its last saturated command did on the device (2.10), books the level
controller's harvest, exchanges energy with the slave tank (2.12)/(2.13),
saturates the reflected force (2.15)-(2.17), adds the level-controller damping
(2.14)/(2.18), publishes the master's motion and desired grasp force towards
the slaves, and advances the device model.

Run-time parameters (validated; a refused value changes nothing):
``tank.desired_J``, ``tank.beta``, ``tank.alpha``, ``tank.limit``,
``velocity_scale``, ``force_scale`` (the operator scaling, 1-DOF and transport), ``clutch_ramp_s``;
a float parameter takes an integer too (``ros2 param set /master velocity_scale 1``).
Clutch: the std_srvs/SetBool service ``master/clutch`` (false = disengage).

Operator device (``master.operator.device`` joy or twist, :mod:`.devices`): the node subscribes
to ``topics.JOY`` (sensor_msgs/Joy) or ``topics.OPERATOR_TWIST`` (geometry_msgs/Twist, or
TwistStamped with ``twist.stamped``), or the scenario's ``topic``, with ``topics.DEVICE_QOS``, and
hands each sample to the device with the node's clock time; an unusable one is counted
(``device_<reason>``). Each sample the device's rules open or close the clutch (deadman
released or stale input: the slaves hold); the clutch service can still open it. Each change of
the device's status is logged and published on /diagnostics (status ``DEVICE_STATUS``, the
values of :meth:`~.devices.DeviceReference.stats`), which the run's summary reports as
``operator_device``. A gamepad gets the force the operator would feel back as rumble
(``sensor_msgs/JoyFeedback`` on ``topics.JOY_FEEDBACK``, at most every 50 ms; ``joy.rumble_full_N``).

Trigger: in lockstep with a relay the node runs on ``lockstep/relay_done``
(after the relay delivered everything due now); without a relay, set
``trigger_topic`` to ``/clock``. With the relay's trigger the sample of tick k also waits
until the reflected force and energy packets the relay delivered at k are in, and the node
then says what it sent (``lockstep/master_sent``): see :mod:`coop_teleop_runtime.lockstep`.
Real-time mode (hardware bridge): ``real_time:=true`` runs the sample on a wall-clock
timer of the node instead (use_sim_time false) with the scenario's period ``dt_s`` (the
one the master model integrates with), stamped with the node's clock.
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped, WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Joy, JoyFeedback
from std_msgs.msg import Float64MultiArray, UInt8MultiArray
from std_srvs.srv import SetBool

from coop_teleop_channel.tank_port import EnergyPacketError
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import (BadMessage, array_msg, bytes_from_msg, channel_payload_msg, force_from_msg,
                                      time_msg, time_ns)
from coop_teleop_runtime.lockstep import DeliveryGate, manifest_msg, publish_counted
from coop_teleop_runtime.node_support import (PeerWatch, RejectionCounter, announce_ready_when_matched,
                                           declare_runtime_parameters, declare_scenario_parameters, guard_untrusted,
                                           guarded_subscription, report_safe_states, run_node)

from .devices import DeviceRejected, attach_device
from .master_side import MasterSide

# status name of the operator device's figures on /diagnostics
DEVICE_STATUS = 'coop_teleop/master/operator_device'


class MasterNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('master', **kwargs)
        path, overrides = declare_scenario_parameters(self)
        self.scenario = load_scenario(path, overrides)
        trigger = self.declare_parameter('trigger_topic', topics.RELAY_DONE).value
        self.side = MasterSide(self.scenario)
        report_safe_states(self, self.side.state)
        self.rejections = RejectionCounter(self)
        self._last_t = -1
        declare_runtime_parameters(self, self.side, descriptions=self.side.RUNTIME)
        self.create_service(SetBool, topics.MASTER_CLUTCH, self._on_clutch)
        self._clutch_asked = True            # what the clutch service asked for
        self.device = attach_device(self.scenario, self.side.model)
        if self.device is not None:
            self._subscribe_device()

        q, pq = topics.CONTROL_QOS, topics.PUBLISH_QOS
        self.pub_pose = self.create_publisher(PoseStamped, topics.channel_topic(topics.MASTER_TX, 'pose'), pq)
        self.pub_twist = self.create_publisher(TwistStamped, topics.channel_topic(topics.MASTER_TX, 'twist'), pq)
        self.pub_grasp = self.create_publisher(WrenchStamped, topics.channel_topic(topics.MASTER_TX, 'grasp_force'), pq)
        self.pub_energy = self.create_publisher(UInt8MultiArray, topics.channel_topic(topics.MASTER_TX, 'energy'), pq)
        self.pub_tank = self.create_publisher(Float64MultiArray, topics.tank_topic('master'), pq)
        self.pub_state = self.create_publisher(Float64MultiArray, topics.MASTER_STATE, pq)
        # guarded when security.allowed_publishers names their topic
        self._reflected_topic = topics.channel_topic(topics.MASTER_RX, 'reflected_force')
        energy_topic = topics.channel_topic(topics.MASTER_RX, 'energy')
        real_time = bool(self.declare_parameter('real_time', False).value)
        lockstep = not real_time and trigger == topics.RELAY_DONE and bool(self.get_parameter('use_sim_time').value)
        self._due = None          # the relay's tick waiting for what it delivered
        self.gate = DeliveryGate(self, [self._reflected_topic, energy_topic], self._try_run, lockstep,
                                 self.rejections)
        self.pub_sent = self.create_publisher(Float64MultiArray, topics.MASTER_SENT, pq) if lockstep else None
        guarded_subscription(self, self.scenario, WrenchStamped, self._reflected_topic,
                             lambda raw: self._on_reflected(self.gate.take(self._reflected_topic, raw)), q, raw=True)
        guarded_subscription(self, self.scenario, UInt8MultiArray, energy_topic,
                             lambda raw: self._on_energy(self.gate.take(energy_topic, raw)), q, raw=True)
        # the slave tank's own energy stream (not the relay's copy): only to notice that the slave side
        # is gone; the operator then feels no stale reflected force (SETP pauses by its peer timeout)
        self.peers = PeerWatch(self, on_change=self._on_peer)
        self.peers.probe('slave_tank', topics.channel_topic(topics.SLAVE_TX, 'energy'), UInt8MultiArray)
        if real_time:
            self.create_timer(self.scenario.dt_s, self._on_timer)
        else:
            self.create_subscription(Clock, trigger, self._on_tick, topics.CONTROL_QOS)
        announce_ready_when_matched(self, 'master', self.scenario)

    def _subscribe_device(self) -> None:
        cfg = self.device.cfg
        if self.device.kind == 'joy':
            msg_type, topic = Joy, cfg.topic or topics.JOY
        else:
            msg_type, topic = (TwistStamped if cfg.stamped else Twist), cfg.topic or topics.OPERATOR_TWIST
        self._device_status = None
        self._device_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.PUBLISH_QOS)
        guarded_subscription(self, self.scenario, msg_type, topic, self._on_device, topics.DEVICE_QOS)
        self._rumble = (self.create_publisher(JoyFeedback, topics.JOY_FEEDBACK, topics.DEVICE_FEEDBACK_QOS)
                        if self.device.kind == 'joy' and cfg.rumble_full_N > 0 else None)
        self.get_logger().info(f'operator device {self.device.kind}: {msg_type.__name__} on '
                               f'{self.resolve_topic_name(topic)}')

    def _on_device(self, msg) -> None:
        t = self.get_clock().now().nanoseconds
        try:
            if isinstance(msg, Joy):
                self.device.offer_joy(msg.axes, msg.buttons, t)
            else:
                twist = msg.twist if isinstance(msg, TwistStamped) else msg
                self.device.offer_twist([twist.linear.x, twist.linear.y, twist.linear.z], t)
        except DeviceRejected as exc:
            self.rejections.reject(f'device_{exc.reason}', str(exc))

    def _drive_clutch(self, t: int) -> None:
        """The device's rules and the clutch service together open or close the clutch for sample t."""
        if self.device is None:
            return
        engaged = self.device.update(t) and self._clutch_asked
        if self.device.status != self._device_status:
            self._device_status = self.device.status
            self.get_logger().info(f'operator device {self.device.kind}: {self.device.status}')
            self._publish_device_status(t)
        self.side.set_clutch(engaged)

    def device_stats(self) -> dict | None:
        """The operator device's figures (:meth:`~.devices.DeviceReference.stats`); None without one."""
        return None if self.device is None else self.device.stats()

    def _publish_device_status(self, t: int) -> None:
        level = DiagnosticStatus.OK if self.device.status in ('driving', 'waiting') else DiagnosticStatus.WARN
        status = DiagnosticStatus(level=level, name=DEVICE_STATUS, hardware_id='master',
                                  message=f'operator device {self.device.kind}: {self.device.status}',
                                  values=[KeyValue(key=k, value=repr(v)) for k, v in self.device.stats().items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = time_msg(t)
        self._device_diagnostics.publish(msg)

    def _on_timer(self) -> None:
        if self.context.ok():            # a timer may still fire while the context shuts down
            self._run(self.get_clock().now().nanoseconds)

    def _on_peer(self, label: str, alive: bool) -> None:
        if not alive:
            self.side.f_env = np.zeros_like(np.asarray(self.side.f_env, dtype=float))

    def _on_clutch(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self._clutch_asked = bool(request.data)
        if self.device is None:
            self.side.set_clutch(request.data)
        response.success = True
        response.message = 'engaged' if request.data else 'disengaged: slaves hold, re-index freely'
        self.get_logger().info(f'clutch {response.message}')
        return response

    def _on_reflected(self, msg: WrenchStamped) -> None:
        try:
            self.side.f_env = force_from_msg(msg)
        except BadMessage as exc:
            self.rejections.reject('bad_reflected_force', str(exc))

    def _on_energy(self, msg: UInt8MultiArray) -> None:
        try:
            self.side.port.receive(bytes_from_msg(msg))
        except EnergyPacketError as exc:
            self.rejections.reject(f'energy_{exc.reason}', str(exc))

    def _on_tick(self, msg: Clock) -> None:
        t = time_ns(msg.clock)
        if t <= self._last_t or (self._due is not None and t <= self._due):
            return
        if self._due is not None:
            # the relay went on without this node's tick (it timed out, or took this node for
            # dead): run it with what is in, so that no tick is left out
            self.rejections.reject('lockstep_overtaken', f'tick {self._due * 1e-9:.3f} s ran when '
                                   f'{t * 1e-9:.3f} s came')
            self._run(self._due)
        self._due = t
        self._try_run()

    def _try_run(self) -> None:
        t = self._due
        if t is not None and self.gate.ready(t, skip=lambda topic: guard_untrusted(self, topic)):
            self._due = None
            self._run(t)

    def _run(self, t: int) -> None:
        if t <= self._last_t:
            return  # repeated tick
        self.gate.ran(t)
        if self._last_t < 0 and t > topics.JOIN_AFTER_NS and self.get_parameter('use_sim_time').value:
            # joining a lockstep loop already running (a restart): bring no energy in
            self.side.port.start_empty()
            self.get_logger().warning(f'joined a running loop at t = {t * 1e-9:.3f} s: the master tank starts empty')
        self._last_t = t
        if guard_untrusted(self, self._reflected_topic):
            # a foreign publisher on the guarded reflected force: its samples are ignored, and the
            # operator feels no stale force either (as when the slave tank is gone)
            self.side.f_env = np.zeros_like(np.asarray(self.side.f_env, dtype=float))
        self._drive_clutch(t)
        out = self.side.tick(t)
        # in the order of topics.SEND_ORDER, the order of the sent manifest
        sent = [[publish_counted(self.pub_energy, channel_payload_msg('energy', out.packet, t))]
                if out.packet is not None else [],
                [publish_counted(self.pub_pose, channel_payload_msg('pose', out.position, t))],
                [publish_counted(self.pub_twist, channel_payload_msg('twist', out.velocity, t))],
                [publish_counted(self.pub_grasp, channel_payload_msg('grasp_force', out.grasp_force, t))]]
        if self.pub_sent is not None:
            self.pub_sent.publish(manifest_msg(t, sent))
        self.pub_tank.publish(array_msg(out.telemetry))
        self.pub_state.publish(array_msg(np.concatenate([[t * 1e-9], out.state])))
        self._send_rumble(t)
        self.side.advance()

    def _send_rumble(self, t: int) -> None:
        intensity = None if self.device is None or self._rumble is None else \
            self.device.rumble(self.side.operator_force, t)
        if intensity is not None:
            self._rumble.publish(JoyFeedback(type=JoyFeedback.TYPE_RUMBLE, id=0, intensity=intensity))


def main(args=None) -> None:
    run_node(MasterNode, args)


if __name__ == '__main__':
    main()
