"""Shared slave tank node: the passivity layer in the slaves' torque path (Remark 2).

All arm controllers send their requested torques here; one tank
(:class:`~coop_teleop_slave.slave_side.SlaveTankSide`) meters the work all
arms did over the last sample, Delta E_s = sum_i tau*_i^T Delta q_i (2.11),
exchanges energy with the master tank (2.12)/(2.13), scales every arm's
request with the same k_s and limits it (2.15)-(2.17), adds each arm's gravity
compensation after the saturation (Remark 4: an empty tank leaves the arms
holding their pose), and publishes the approved commands. It is also the slave
side's sender of the reflected force f_e towards the master.

Run-time parameters (validated): ``tank.desired_J``, ``tank.beta``,
``tank.alpha``, ``tank.limit``.

Position-controlled arms (``controller.mode: velocity``, the hardware bridge): the
node takes ``position_request`` instead of ``effort_request`` and publishes the
approved joint references on ``position_command`` (n positions, the ros2_control
forward position controller convention); the tank meters the position loop as a
servo spring, see :mod:`coop_teleop_slave.slave_side`.

Dead peers (QoS liveliness, :class:`~coop_teleop_runtime.node_support.PeerWatch`): when an
arm controller is gone, its arm is served with the brake hold (a passive joint spring
and damper around where the arm was, with the contact torque it had and the nominal
gravity torque; position mode: stay where it is) once the
other arms' requests of the tick are in and ``lost_grace_s`` has passed, so the other
arms go on; a master that is gone is logged (the controllers hold by their command
timeout, SETP pauses by its peer timeout). A tank node that joins a lockstep loop
already running (restarted: its first tick is not t = 0) starts empty, so a restart
brings no energy in; it brakes every arm until SETP has filled it to its desired level,
then blends the approved commands in (SlaveTankSide.rejoin).

Lockstep (:mod:`coop_teleop_runtime.lockstep`): tick k is served only once the energy packets
the relay delivered at k are in too, and the node then says what it sent towards the
master (``lockstep/slave_sent``), so the relay books them at k whatever the load. Order of
publication within a tick: energy packet, reflected force and their manifest, the tank
telemetry, approved commands last.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, UInt8MultiArray

from coop_teleop_channel.tank_port import EnergyPacketError
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import (BadMessage, array_msg, bytes_from_msg, channel_payload_msg, force_from_msg,
                                      joints_from_msg, time_ns)
from coop_teleop_runtime.lockstep import DeliveryGate, manifest_msg, publish_counted, wall_timer
from coop_teleop_runtime.node_support import (PeerWatch, RejectionCounter, announce_ready_when_matched,
                                           declare_runtime_parameters, declare_scenario_parameters, guard_untrusted,
                                           guarded_subscription, report_safe_states, run_node)

from .request_wire import COMMAND_TOPIC, TOPIC, request_from_msg
from .slave_side import SlaveTankSide


class SlaveTankNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('slave_tank', **kwargs)
        path, overrides = declare_scenario_parameters(self)
        self.scenario = load_scenario(path, overrides)
        self.side = SlaveTankSide(self.scenario)
        report_safe_states(self, self.side.state)
        self.arms = self.side.arms
        self.rejections = RejectionCounter(self)
        declare_runtime_parameters(self, self.side, descriptions=self.side.RUNTIME)
        self._states: dict[int, dict] = {}      # tick -> arm -> (q, qdot)
        self._requests: dict[int, dict] = {}    # tick -> arm -> TorqueRequest / PositionRequest
        self._force = {a: np.zeros(3) for a, _ in self.arms}
        self._last_t = -1
        self.peers = PeerWatch(self)
        self.lost_grace_s = float(self.declare_parameter('lost_grace_s', 0.02).value)
        self.held_ticks = 0
        self._complete_at: dict[int, float] = {}   # tick -> wall time all joint states of it were in
        q, pq = topics.CONTROL_QOS, topics.PUBLISH_QOS
        self.position_mode = self.side.position_mode
        request_topic, command_topic = TOPIC[self.side.request_type], COMMAND_TOPIC[self.side.request_type]
        self._bad_request = f'bad_{request_topic}'
        self.pub_cmd = {}
        self._request_topics = {a: topics.arm_topic(a, request_topic) for a, _ in self.arms}
        for a, n in self.arms:
            self.pub_cmd[a] = self.create_publisher(Float64MultiArray, topics.arm_topic(a, command_topic), pq)
            self.create_subscription(JointState, topics.arm_topic(a, 'joint_states'),
                                     lambda m, a=a, n=n: self._on_joints(a, n, m), q)
            self.create_subscription(WrenchStamped, topics.arm_topic(a, 'wrench'),
                                     lambda m, a=a: self._on_wrench(a, m), q)
            guarded_subscription(self, self.scenario, Float64MultiArray, topics.arm_topic(a, request_topic),
                                 lambda m, a=a, n=n: self._on_request(a, n, m), q,
                                 event_callbacks=self.peers.callbacks(f'request/{a}'))
        self.pub_energy = self.create_publisher(UInt8MultiArray, topics.channel_topic(topics.SLAVE_TX, 'energy'), pq)
        self.pub_reflected = self.create_publisher(
            WrenchStamped, topics.channel_topic(topics.SLAVE_TX, 'reflected_force'), topics.PUBLISH_QOS)
        self.pub_tank = self.create_publisher(Float64MultiArray, topics.tank_topic('slave'), topics.PUBLISH_QOS)
        energy_topic = topics.channel_topic(topics.SLAVE_RX, 'energy')
        lockstep = bool(self.get_parameter('use_sim_time').value)
        self.gate = DeliveryGate(self, [energy_topic], self._retry, lockstep, self.rejections)
        self.pub_sent = self.create_publisher(Float64MultiArray, topics.SLAVE_SENT, pq) if lockstep else None
        guarded_subscription(self, self.scenario, UInt8MultiArray, energy_topic,
                             lambda raw: self._on_energy(self.gate.take(energy_topic, raw)), q, raw=True)
        # the master's own energy stream (not the relay's copy): only to notice that the master is gone
        self.peers.probe('master', topics.channel_topic(topics.MASTER_TX, 'energy'), UInt8MultiArray)
        wall_timer(self, 0.005, self._on_hold_check)   # sim time stands still while a tick waits
        announce_ready_when_matched(self, 'slave_tank', self.scenario)

    # ------------------------------------------------------------------ inputs
    def _on_joints(self, arm: str, n: int, msg: JointState) -> None:
        try:
            q, dq = joints_from_msg(msg, n)
        except BadMessage as exc:
            self.rejections.reject('bad_joint_state', f'{arm}: {exc}')
            return
        t = time_ns(msg.header.stamp)
        if t > self._last_t:
            effort = np.asarray(msg.effort, dtype=float)     # applied torque, optional (for the brake)
            applied = effort if effort.shape == (n,) and np.all(np.isfinite(effort)) else None
            self._states.setdefault(t, {})[arm] = (q, dq, applied)
            self._maybe_serve(t)

    def _on_wrench(self, arm: str, msg: WrenchStamped) -> None:
        try:
            self._force[arm] = force_from_msg(msg)
        except BadMessage as exc:
            self.rejections.reject('bad_wrench', f'{arm}: {exc}')

    def _on_energy(self, msg: UInt8MultiArray) -> None:
        try:
            self.side.port.receive(bytes_from_msg(msg))
        except EnergyPacketError as exc:
            self.rejections.reject(f'energy_{exc.reason}', str(exc))

    def _on_request(self, arm: str, n: int, msg: Float64MultiArray) -> None:
        try:
            t, request = request_from_msg(msg, n, self.side.request_type)
        except BadMessage as exc:
            self.rejections.reject(self._bad_request, f'{arm}: {exc}')
            return
        if t > self._last_t:
            self._requests.setdefault(t, {}).setdefault(arm, request)
            self._maybe_serve(t)

    def _on_hold_check(self) -> None:
        """Serve the newest complete tick with hold requests for the arms whose controller is gone
        (or whose guarded request topic has a foreign publisher: its requests are ignored)."""
        for t in sorted(self._complete_at, reverse=True)[:1]:
            if t <= self._last_t:
                continue
            requests = self._requests.setdefault(t, {})
            missing = [a for a, _ in self.arms if a not in requests]
            if not missing or not all(self.peers.lost(f'request/{a}') or guard_untrusted(self, self._request_topics[a])
                                      for a in missing):
                continue
            if time.monotonic() - self._complete_at[t] < self.lost_grace_s:
                continue
            for a in missing:
                q, dq, applied = self._states[t][a]
                requests[a] = self.side.hold_request(a, q, dq, applied, self._force[a])
            self.held_ticks += 1
            self._maybe_serve(t)

    def _retry(self) -> None:
        """Try the ticks that wait (for what the relay delivered), oldest first."""
        for t in sorted(self._states):
            if t > self._last_t:
                self._maybe_serve(t)

    def _maybe_serve(self, t: int) -> None:
        """Serve tick t once every arm's joint state and request of that tick, and what the
        relay delivered at it, are in (any order)."""
        states, requests = self._states.get(t, {}), self._requests.get(t, {})
        if len(states) == len(self.arms) and t not in self._complete_at:
            self._complete_at[t] = time.monotonic()
        if len(states) < len(self.arms) or len(requests) < len(self.arms) \
                or not self.gate.ready(t, skip=lambda topic: guard_untrusted(self, topic)):
            return
        if self._last_t < 0 and t > topics.JOIN_AFTER_NS and self.get_parameter('use_sim_time').value:
            # joining a lockstep loop that is already running (a restart): bring no energy in
            self.get_logger().warning(f'joined a running loop at t = {t * 1e-9:.3f} s: the slave tank starts empty '
                                      'and brakes the arms until it is filled')
            self.side.rejoin(t)
        self._last_t = t
        self.gate.ran(t)
        q = {a: states[a][0] for a, _ in self.arms}
        dq = {a: states[a][1] for a, _ in self.arms}
        if self.position_mode:
            out = self.side.serve_position(t, q, dq, requests, self._force)
        else:
            out = self.side.serve(t, q, dq, requests, self._force, {a: states[a][2] for a, _ in self.arms})
        for book in (self._states, self._requests, self._complete_at):   # forget this tick and anything older
            for old in [s for s in book if s <= t]:
                del book[old]
        # in the order of topics.SEND_ORDER, the order of the sent manifest
        sent = [[publish_counted(self.pub_energy, channel_payload_msg('energy', out.packet, t))]
                if out.packet is not None else [],
                [publish_counted(self.pub_reflected, channel_payload_msg('reflected_force', out.reflected_force, t))]]
        if self.pub_sent is not None:
            self.pub_sent.publish(manifest_msg(t, sent))
        self.pub_tank.publish(array_msg(out.telemetry))
        for a, cmd in out.commands.items():
            self.pub_cmd[a].publish(array_msg(cmd))


def main(args=None) -> None:
    run_node(SlaveTankNode, args)


if __name__ == '__main__':
    main()
