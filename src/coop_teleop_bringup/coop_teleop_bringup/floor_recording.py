"""A floor run recorded as the graph's recorder records it: the floor engine of ``coop-teleop run``.

:class:`FloorRecording` is a :class:`~coop_teleop_bringup.floor.FloorObserver` that builds, at
the floor's events, the messages the graph's nodes publish on the topics the graph records
(``topics.graph_topics``), with the nodes' own conversions (``coop_teleop_msgs.convert``,
``request_wire.request_msg``) and the same stamps, and keeps them serialized as the
:class:`~coop_teleop_bringup.recorder.Recorder` does (:class:`~coop_teleop_bringup.recorder.RecordedTopics`):
``summarize``, ``write_results`` (CSVs, bag) and ``plot_run`` read it unchanged.

The receive time of every message is the tick it was published at, as the graph's recorder
stamps it in one process (the sim time of the last ``/clock``). What the graph records and a
floor recording does not have: ``/diagnostics`` (the nodes' safe-state transitions; the floor
has no safe-state machines), the repeats a node publishes when a tick is late (the floor
has no late ticks) and an arm's hold request after a rejected input (the floor does not tell
its observers that request). Energy packets are signed with the run's own key, as in a graph
run (isolation.run_key_override). The tank telemetry, the master state and the effort commands are taken
from ``run_floor``'s arrays after the run (:meth:`FloorRecording.finish`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from coop_teleop_description.scenario_model import Scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import (array_msg, channel_payload_msg, clock_msg, joint_state_msg, point_msg,
                                      pose_msg, twist_msg, wrench_msg)
from coop_teleop_slave.request_wire import request_msg

from .floor import FloorObserver
from .recorder import RecordedTopics

_SIDE = {('master_to_slave', 'sent'): topics.MASTER_TX, ('master_to_slave', 'delivered'): topics.SLAVE_RX,
         ('slave_to_master', 'sent'): topics.SLAVE_TX, ('slave_to_master', 'delivered'): topics.MASTER_RX}


class FloorRecording(RecordedTopics, FloorObserver):
    """The graph's recording of a floor run; ``snapshot_dir``: also the plant's start/middle/end
    pictures (a world that can render), as the plant node's ``snapshot_dir``."""

    def __init__(self, scenario: Scenario, arms: list[str], snapshot_dir: str | Path | None = None) -> None:
        self.topic_types = dict(topics.graph_topics(arms))
        self.data = {t: [] for t in self.topic_types}
        self.arms = list(arms)
        self.dt_ns = int(round(scenario.dt_s * 1e9))
        self.n_ticks = int(round(scenario.duration_s / scenario.dt_s))
        self.snapshot_dir = None if snapshot_dir is None else Path(snapshot_dir)
        self.snapshots: list[str] = []
        self._captured: dict = {}
        self.rejected: dict[str, int] = {}

    def _put(self, topic: str, t_ns: int, msg) -> None:
        self.record(topic, t_ns, serialize_message(msg))

    def on_delivery(self, t_ns, direction, name, value, stamp_ns):
        self._put(topics.channel_topic(_SIDE[direction, 'delivered'], name), t_ns, channel_payload_msg(name, value, stamp_ns))

    def on_send(self, t_ns, direction, name, value):
        self._put(topics.channel_topic(_SIDE[direction, 'sent'], name), t_ns, channel_payload_msg(name, value, t_ns))

    def after_sensors(self, t_ns, world, readings):
        # the plant's tick (plant_node._publish_tick, _publish_sensors), after the relay's
        self._put(topics.CLOCK, t_ns, clock_msg(t_ns))
        self._put(topics.RELAY_DONE, t_ns, clock_msg(t_ns))
        state = world.object_state()
        if state is not None:
            self._put(topics.OBJECT_POSE, t_ns, pose_msg(state[0], t_ns))
            self._put(topics.OBJECT_TWIST, t_ns, twist_msg(state[1], t_ns))
        for arm, r in readings.items():
            self._put(topics.arm_topic(arm, 'wrench'), t_ns, wrench_msg(r.force, t_ns))
            self._put(topics.arm_topic(arm, 'ee_position'), t_ns, point_msg(r.ee_position, t_ns))
            self._put(topics.arm_topic(arm, 'joint_states'), t_ns,
                      joint_state_msg(world.joint_names[arm], r.q, r.dq, r.effort, t_ns))
        if t_ns == 0:
            self._snapshot('start', world)

    def after_control(self, t_ns, arm, result):
        if result is None:          # the node publishes its hold request; the floor does not say which
            return
        request, diag = result
        self._put(topics.arm_topic(arm, 'effort_request'), t_ns, request_msg(t_ns, request))
        if diag is not None:
            self._put(topics.arm_topic(arm, 'diagnostics'), t_ns, array_msg(np.concatenate([[t_ns * 1e-9], diag])))

    def after_plant_step(self, t_ns, world):
        k = t_ns // self.dt_ns + 1                      # ticks done
        if k == self.n_ticks // 2 and k < self.n_ticks:
            self._snapshot('middle', world)
        if k == self.n_ticks:
            self._snapshot('end', world)

    def _snapshot(self, label: str, world) -> None:
        """As plant_node._snapshot: keep copies of the state, draw the pictures after the last tick."""
        state = world.capture() if self.snapshot_dir is not None else None
        if state is None:
            return
        self._captured[label] = state
        if label == 'end':
            from coop_teleop_sim.transport_world import save_snapshot
            try:
                self.snapshot_dir.mkdir(parents=True, exist_ok=True)
                for name, s in self._captured.items():
                    self.snapshots.append(save_snapshot(world, self.snapshot_dir / f'snapshot_{name}.png', state=s))
            except Exception as exc:     # a picture must never stop the run: counted as the plant does
                self.rejected['snapshot_failed'] = self.rejected.get('snapshot_failed', 0) + 1
                print(f'coop-teleop: snapshot {label}: {exc}', file=sys.stderr)

    def finish(self, floor: dict) -> None:
        """The telemetry of a finished ``run_floor`` (its arrays): the tanks', the master's state
        and the approved effort commands, each received at the tick it was published at."""
        def stamp(row) -> int:
            return int(round(row[0] * 1e9))
        for side in ('master', 'slave'):
            for row in floor[f'tank_{side}']:
                self._put(topics.tank_topic(side), stamp(row), array_msg(row))
        for row in floor['master_state']:
            self._put(topics.MASTER_STATE, stamp(row), array_msg(row))
        for arm in self.arms:
            for k, cmd in enumerate(floor['commands'][arm]):
                self._put(topics.arm_topic(arm, 'effort_command'), k * self.dt_ns, array_msg(cmd))
        for rows in self.data.values():
            rows.sort(key=lambda r: r[0])      # stable: the order within a tick stays
