"""Hardware bridge node: position-controlled robots over Robot Raconteur in place of the plant node.

Same sensor contract as the plant node, in real time (wall clock, no /clock):
every ``dt_s`` of the scenario (a wall timer; 100 Hz in ``transport_rr_planar``)
it publishes, for every arm and with one stamp (the wall-clock time of the
sample, ns), ``arms/<arm>/wrench`` (the force the end-effector exerts on the
object), ``arms/<arm>/ee_position`` and, last, ``arms/<arm>/joint_states``. It
subscribes to ``arms/<arm>/position_command`` (n joint positions, the approved
references of the slave tank) and hands them to the ROS-free bridge
(:class:`~coop_teleop_hardware.bridge_process.RRBridge`), whose loop, in a process of its
own, writes a reference to every robot at ``hardware.rate_hz`` (500 Hz by default) and reads
the joint angles; the node exchanges the newest command and reading with it through shared
memory.

The contact force comes from ``hardware.force.source``: ``deformation`` computes
it from the end-effector positions as in thesis 4.2.2, (4.30)
(:func:`~coop_teleop_hardware.force_model.deformation_forces`); ``service`` reads a
``com.robotraconteur.sensor.WrenchSensor`` per arm (``hardware.arms.<arm>.force_url``).
The end-effector position is the forward kinematics of the robot file with the
measured joint angles (what the robot's own kinematics would report).

While any arm's service is lost nothing is published (the controllers and the
slave tank pause, the robots hold their last reference in their own loop), the
outage is logged once and counted (``rejections['arm_disconnected']``); when the
service is back the bridge resumes from the measured joint angles.

Missing commands (a dead slave tank): the robots hold the last approved reference (their
own position loop keeps them there, with their own gravity compensation; the bridge keeps
writing it). The bridge notices within a bounded time: the ``position_command``
publisher's QoS liveliness (one lease, :class:`~coop_teleop_runtime.node_support.PeerWatch`)
and, per sample, no command for ``command_timeout_s`` (wall) after the first one, logged
once per burst and counted (``rejections['missed_command']``, ``stats()['held_samples']``).

Parameters: ``scenario_file``, ``scenario_overrides`` (e.g.
``hardware.arms.right.url=rr+tcp://192.168.1.10:52511?service=robot``),
``stats_period_s`` (log the loop statistics this often; 0 = only at exit),
``loop_process`` (true: the 500 Hz loop runs in its own process; false: in a thread of the
node's process, where it shares the GIL with the executor; kept to measure the difference),
``gil_switch_interval_s`` (0.5 ms, only with ``loop_process`` false: Python's thread switch
interval for this process, so the loop thread does not wait up to the default 5 ms behind
executor callbacks; 0 keeps it), ``loop_priority`` (0: normal scheduling; 1-99: the loop
process runs under SCHED_FIFO at that priority, if the system allows it),
``command_timeout_s`` (0.1: a sample without a command for this long counts as held).

On shutdown (``destroy_node``) the loop writes the measured joint angles as every connected
arm's hold reference before it disconnects; the loop process does the same on SIGTERM and when
the node's process is gone.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
from rclpy._rclpy_pybind11 import RCLError
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import BadMessage, array_from_msg, joint_state_msg, point_msg, wrench_msg
from coop_teleop_runtime.node_support import (PeerWatch, RejectionCounter, declare_scenario_parameters,
                                           guarded_subscription, run_node)

from .bridge_loop import BridgeLoop
from .bridge_process import RRBridge
from .config import BridgeConfig
from .force_model import BridgeModel


class RRBridgeNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('rr_bridge', **kwargs)
        path, overrides = declare_scenario_parameters(self)
        self.stats_period_s = float(self.declare_parameter('stats_period_s', 10.0).value)
        in_process = not bool(self.declare_parameter('loop_process', True).value)
        # a loop thread in this process waits for the GIL behind the executor's callbacks, up to the
        # switch interval (default 5 ms); a shorter one bounds that wait (process-wide setting)
        switch = float(self.declare_parameter('gil_switch_interval_s', 0.0005).value)
        if in_process and switch > 0:
            sys.setswitchinterval(switch)
        self.scenario = load_scenario(path, overrides)
        self.cfg = BridgeConfig.from_scenario(self.scenario)
        self.model = BridgeModel(self.scenario, self.cfg)
        self.dt = self.scenario.dt_s
        self.rejections = RejectionCounter(self)
        self.joint_names = {a: [f'{a}_{j}' for j in arm.joint_names] for a, arm in self.model.arms.items()}
        self.samples = 0
        self.skipped = 0
        priority = int(self.declare_parameter('loop_priority', 0).value)
        if not 0 <= priority <= 99:
            raise SystemExit(f'rr_bridge: loop_priority must be in 0..99, got {priority}')
        arms = [(a, arm.n) for a, arm in self.model.arms.items()]
        self.bridge = (BridgeLoop(self.cfg, arms, log=self._log) if in_process
                       else RRBridge(self.cfg, arms, log=self._log, priority=priority))
        self.command_timeout_s = float(self.declare_parameter('command_timeout_s', 0.1).value)
        if not self.command_timeout_s > 0:
            raise SystemExit(f'rr_bridge: command_timeout_s must be > 0, got {self.command_timeout_s}')
        self.peers = PeerWatch(self)
        self._commanded_at: dict[str, float] = {}     # arm -> wall time of its last good command
        self.held_samples = 0
        self.max_reading_age_s = 0.0                  # the oldest joint angles a published sample carried
        pq, q = topics.PUBLISH_QOS, topics.CONTROL_QOS
        self.pub = {}
        for a, arm in self.model.arms.items():
            self.pub[a] = (self.create_publisher(topics.ARM_TOPICS['wrench'], topics.arm_topic(a, 'wrench'), pq),
                           self.create_publisher(topics.ARM_TOPICS['ee_position'], topics.arm_topic(a, 'ee_position'),
                                                 pq),
                           self.create_publisher(topics.ARM_TOPICS['joint_states'],
                                                 topics.arm_topic(a, 'joint_states'), pq))
            guarded_subscription(self, self.scenario, Float64MultiArray, topics.arm_topic(a, 'position_command'),
                                 lambda m, a=a, n=arm.n: self._on_command(a, n, m), q,
                                 event_callbacks=self.peers.callbacks(f'position_command/{a}'))
        self.bridge.start()
        self.create_timer(self.dt, self._on_timer)
        if self.stats_period_s > 0:
            self.create_timer(self.stats_period_s, self._log_stats)
        self.get_logger().info(f'bridge to {", ".join(f"{a}: {c.url}" for a, c in self.cfg.arms.items())}; '
                               f'{self.cfg.rate_hz:g} Hz references, sensors every {self.dt * 1e3:g} ms, '
                               f'force from {self.cfg.force_source}')

    def _log(self, level: str, text: str) -> None:
        if not self.context.ok():           # after shutdown (the loop's last lines): no /rosout to publish to
            print(f'[{level.upper()}] [rr_bridge]: {text}', file=sys.stderr, flush=True)
            return
        logger = self.get_logger()          # one call site per severity (rclpy requires it)
        if level == 'error':
            logger.error(text)
        elif level == 'warn':
            logger.warning(text)
        else:
            logger.info(text)

    def _on_command(self, arm: str, n: int, msg: Float64MultiArray) -> None:
        try:
            q_ref = array_from_msg(msg, (n,))
            self.bridge.command(arm, q_ref)
            self._commanded_at[arm] = time.monotonic()
        except (BadMessage, ValueError) as exc:
            self.rejections.reject('bad_position_command', f'{arm}: {exc}')

    def _on_timer(self) -> None:
        if not self.context.ok():       # a timer may still fire while the context shuts down
            return
        snap = self.bridge.snapshot()
        lost = [a for a, r in snap.items()
                if not r.connected or (self.cfg.force_source == 'service' and r.force is None)]
        if lost:
            self.skipped += 1
            self._commanded_at.clear()      # no sensors out, no commands due: re-armed by the next command
            if self.samples > 0:            # not yet connected at start-up is not an outage
                self.rejections.reject('arm_disconnected', f'no sensor data: {lost} not connected; robots hold')
            return
        now = time.monotonic()
        stale = [a for a, at in self._commanded_at.items() if now - at > self.command_timeout_s]
        if stale:                         # the robots hold the last reference (module doc)
            self.held_samples += 1
            self.rejections.reject('missed_command', f'no position command from {stale} for '
                                   f'{self.command_timeout_s:g} s: holding the last reference')
        t = self.get_clock().now().nanoseconds
        self.max_reading_age_s = max(self.max_reading_age_s, now - min(r.time for r in snap.values()))
        q = {a: r.q for a, r in snap.items()}
        positions = self.model.ee_positions(q)
        forces = self.model.forces(positions, {a: r.force for a, r in snap.items()})
        try:
            for a in self.model.arms:
                wrench_pub, ee_pub, _ = self.pub[a]
                wrench_pub.publish(wrench_msg(forces[a], t))
                ee_pub.publish(point_msg(positions[a], t))
            for a, r in snap.items():                     # joint states last: they trigger the controllers
                self.pub[a][2].publish(joint_state_msg(self.joint_names[a], r.q, r.dq, np.zeros(r.q.size), t))
        except RCLError:
            if self.context.ok():
                raise
            return                      # the context shut down (a signal) while this sample was published
        self.samples += 1

    def stats(self) -> dict:
        out = self.bridge.stats()
        out.update(samples_published=self.samples, samples_skipped=self.skipped, held_samples=self.held_samples,
                   max_reading_age_s=self.max_reading_age_s,
                   liveliness=[(round(t, 4), label, n) for t, label, n in self.peers.events],
                   rejections=self.rejections.as_dict())
        return out

    def _log_stats(self) -> None:
        s = self.stats()
        self.get_logger().info(
            f'bridge loop {s["rate_hz_achieved"]:.1f} Hz (nominal {s["rate_hz_nominal"]:g}), period p50 '
            f'{s["period_ms_p50"]:.3f} ms p99 {s["period_ms_p99"]:.3f} ms, missed {s["missed_cycles"]}; '
            f'published {self.samples}, skipped {self.skipped}')

    def destroy_node(self):
        self.bridge.stop()
        return super().destroy_node()


def main(args=None) -> None:
    def on_exit(node):
        node.get_logger().info('bridge statistics: ' + json.dumps(node.stats()))
    run_node(RRBridgeNode, args, on_exit=on_exit)


if __name__ == '__main__':
    main()
