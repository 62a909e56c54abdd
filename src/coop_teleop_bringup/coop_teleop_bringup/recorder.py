"""Recorder node: every topic of the graph, as serialized CDR, into a rosbag2 (MCAP) folder.

Messages are taken raw (``raw=True``): nothing is decoded while the graph
runs. At the end :meth:`Recorder.write_bag` writes ``metadata.yaml`` plus one
``.mcap`` file with the rosbags library (readable by ``ros2 bag``, Foxglove
and rosbags), and :meth:`Recorder.messages` deserializes a topic for analysis.
The receive time stamped on each message is the simulated time of the last
``/clock`` tick (the ROS time of the recorder, which runs on sim time).

Every ``topics.RECORDER_EVERY`` ticks it publishes the newest ``/clock`` it has taken on
``lockstep/recorder_at``: a plant in another process with ``recorder_window_ticks`` waits
for it, so a recorder that falls behind (a loaded machine) slows the run down instead of
losing samples when the DDS histories (1000 samples per topic) overflow. Before the run it
reports t = 0 once its readers have matched every publisher in the graph (:meth:`matched`),
and such a plant starts only then: the writer side seeing the reader is not enough, a
volatile reader that matches the writer later misses what was published before.
"""

from __future__ import annotations

import time
from pathlib import Path

from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import clock_msg


def ros_type_name(msg_type: type) -> str:
    """'geometry_msgs/msg/WrenchStamped' for the class WrenchStamped."""
    module = msg_type.__module__.split('.')[0]
    return f'{module}/msg/{msg_type.__name__}'


class RecordedTopics:
    """Serialized messages by topic (``data[topic] = [(receive time ns, CDR bytes)]``, with
    ``topic_types``): what the analysis, the CSVs, the figures and the bag read, whichever
    engine recorded them (:class:`Recorder`, ``floor_recording.FloorRecording``)."""

    topic_types: dict[str, type]
    data: dict[str, list[tuple[int, bytes]]]

    def messages(self, topic: str):
        """(receive time ns, message) of every message recorded on ``topic`` (a list the caller
        must not change). Each message is deserialized once: the summary, the CSVs and the figures
        read the same topics, and deserializing is most of what they cost."""
        rows = self.data[topic]
        cache = self.__dict__.setdefault('_deserialized', {})
        done = cache.setdefault(topic, [])
        if len(done) < len(rows):
            msg_type = self.topic_types[topic]
            done.extend((t, deserialize_message(raw, msg_type)) for t, raw in rows[len(done):])
        return done

    def count(self) -> dict[str, int]:
        return {t: len(v) for t, v in self.data.items()}

    def write_bag(self, folder: Path) -> Path:
        """Write a rosbag2 folder (metadata.yaml + MCAP, ROS 2 CDR) with every recorded topic."""
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
        store = get_typestore(Stores.ROS2_JAZZY)
        folder = Path(folder)
        with Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
            for topic, msg_type in self.topic_types.items():
                rows = self.data[topic]
                if not rows:
                    continue
                conn = writer.add_connection(topic, ros_type_name(msg_type), typestore=store)
                for t, raw in rows:
                    writer.write(conn, t, raw)
        return folder


class Recorder(RecordedTopics, Node):
    def __init__(self, topic_types: list[tuple[str, type]], **kwargs) -> None:
        super().__init__('recorder', **kwargs)
        self.topic_types = dict(topic_types)
        self.data: dict[str, list[tuple[int, bytes]]] = {t: [] for t in self.topic_types}
        self._now = 0
        self.clock_wall = [None, None]       # wall time of the first and the last /clock received
        self._subs = {topic: self.create_subscription(msg_type, topic, lambda raw, t=topic: self._on(t, raw),
                                                      topics.RECORD_QOS, raw=True)
                      for topic, msg_type in self.topic_types.items()}
        self._progress = self.create_publisher(Clock, topics.RECORDER_AT, topics.CONTROL_QOS)
        self._clocks = 0
        # before the run: say "ready" (a report of t = 0) every 0.1 s (wall) once every reader has
        # matched the publishers the graph lists, so a waiting plant starts no earlier
        self._ready_timer = self.create_timer(0.1, self._announce_ready,
                                              clock=RosClock(clock_type=ClockType.STEADY_TIME))

    def matched(self) -> bool:
        """Every recorded topic with publishers in the ROS graph has them all matched by this
        recorder's reader, and /clock has one: nothing published from now on is missed (the
        readers are volatile, and a reader that matches late misses what came before)."""
        if self._subs[topics.CLOCK].get_publisher_count() < 1:
            return False
        return all(sub.get_publisher_count() >= self.count_publishers(topic) for topic, sub in self._subs.items())

    def _announce_ready(self) -> None:
        if self._clocks:                 # the run has started: the progress reports take over
            self._ready_timer.cancel()
        elif self.matched():
            self._progress.publish(clock_msg(0))

    def _on(self, topic: str, raw: bytes) -> None:
        if topic == topics.CLOCK:
            # the first 8 bytes of a CDR Clock after the 4-byte header: int32 sec, uint32 nanosec
            sec = int.from_bytes(raw[4:8], 'little', signed=True)
            nsec = int.from_bytes(raw[8:12], 'little')
            self._now = max(self._now, sec * 1_000_000_000 + nsec)
            now = time.monotonic()
            if self.clock_wall[0] is None:
                self.clock_wall[0] = now
            self.clock_wall[1] = now
            self._clocks += 1
            if self._clocks % topics.RECORDER_EVERY == 0:
                self._progress.publish(clock_msg(self._now))
        self.data[topic].append((self._now, raw))
