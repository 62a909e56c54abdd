"""Recorder node: every topic of the graph, as serialized CDR, into a rosbag2 (MCAP) folder.

Messages are taken raw (``raw=True``): nothing is decoded while the graph
runs. With :meth:`RecordedTopics.stream_to` each message goes to the bag as it
arrives (:class:`BagStream`: one ``.mcap`` file written in chunks while the run
goes, ``metadata.yaml`` on close; readable by ``ros2 bag``, Foxglove and
rosbags), and only the topics the analysis reads stay in memory; without it every
topic stays in memory and :meth:`RecordedTopics.write_bag` writes the bag at the
end. :meth:`Recorder.messages` deserializes a topic for analysis.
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

import shutil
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


class BagStream:
    """A rosbag2 folder (one MCAP file, ROS 2 CDR) written while the run goes.

    The rosbags Writer writes it (the same schemas, QoS metadata and ``metadata.yaml`` as
    ``ros2 bag``'s). It holds the open chunk in memory and writes it out when it passes
    1 MiB uncompressed (rosbags' own bound); :meth:`write` also writes it out when a
    message comes ``FLUSH_S`` of wall time after the last write-out, and the file is then
    flushed to the operating system. A process killed at any moment leaves an MCAP file
    whose complete chunks any MCAP reader reads in order (bagio.mcap_records; what is lost
    is the open chunk, under 1 MiB and under ``FLUSH_S``), and ``coop-teleop bag-reindex``
    (bagio.reindex) makes the folder a whole rosbag2 bag again. :meth:`close` writes the
    MCAP summary and ``metadata.yaml``. A topic is added to the bag at its first message
    (a topic nobody published on is not in the bag).

    The chunk is written out through the rosbags MCAP storage's own ``close_chunk``
    (rosbags is pinned in requirements.txt; its Writer has no public flush)."""

    FLUSH_S = 1.0

    def __init__(self, folder: str | Path, type_names: dict[str, str]) -> None:
        """``type_names``: every topic that may be written, with its ROS 2 type name
        (``geometry_msgs/msg/WrenchStamped``)."""
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
        self.folder = Path(folder)
        if self.folder.exists():
            shutil.rmtree(self.folder)
        self._types = type_names
        self._store = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.folder, version=8, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict = {}
        self._next_flush = time.monotonic() + self.FLUSH_S
        self.closed = False

    def write(self, topic: str, t_ns: int, raw: bytes) -> None:
        """One message; after :meth:`close` (the run's results are written) nothing is written."""
        if self.closed:
            return
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._conns[topic] = self._writer.add_connection(topic, self._types[topic], typestore=self._store)
        self._writer.write(conn, t_ns, raw)
        if time.monotonic() >= self._next_flush:
            self.flush()

    def flush(self) -> None:
        """Write the open chunk out and hand the file to the operating system."""
        if self.closed:
            return
        storage = self._writer.storage
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
        self._next_flush = time.monotonic() + self.FLUSH_S

    def close(self) -> Path:
        """The MCAP summary and ``metadata.yaml``; the folder. Closing twice is closing once."""
        if not self.closed:
            self.closed = True
            self._writer.close()
        return self.folder


class CountedTopic:
    """In place of a topic's list of rows when the topic goes to the bag only: counts them."""

    __slots__ = ('n', 'topic')

    def __init__(self, topic: str) -> None:
        self.topic, self.n = topic, 0

    def append(self, row) -> None:
        self.n += 1

    def sort(self, key=None) -> None:
        pass

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, index):
        raise LookupError(f'{self.topic} is not kept in memory (only in the bag): read it with bagio.open_bag')


class RecordedTopics:
    """Serialized messages by topic (``data[topic] = [(receive time ns, CDR bytes)]``, with
    ``topic_types``): what the analysis, the CSVs, the figures and the bag read, whichever
    engine recorded them (:class:`Recorder`, ``floor_recording.FloorRecording``).
    With a :class:`BagStream` (:meth:`stream_to`) a topic outside ``keep`` is only counted
    in ``data`` (:class:`CountedTopic`): its messages are in the bag."""

    topic_types: dict[str, type]
    data: dict[str, list[tuple[int, bytes]]]
    bag: BagStream | None = None

    def stream_to(self, folder: str | Path, keep) -> BagStream:
        """From now on write every message to the bag ``folder`` as it is recorded, and keep in
        memory only the topics in ``keep`` (call it before the first message)."""
        self.bag = BagStream(folder, self.type_names())
        keep = set(keep)
        for topic in self.topic_types:
            if topic not in keep:
                self.data[topic] = CountedTopic(topic)
        return self.bag

    def record(self, topic: str, t_ns: int, raw: bytes) -> None:
        self.data[topic].append((t_ns, raw))
        if self.bag is not None:
            self.bag.write(topic, t_ns, raw)

    # deserialized messages kept for the next reader of their topic, at most: about 6 s of
    # transport_base's kept topics (16 a tick); a longer run deserializes a topic per reader
    CACHE_MESSAGES = 100_000

    def messages(self, topic: str):
        """(receive time ns, message) of every message recorded on ``topic`` (a list the caller
        must not change). The summary, the CSVs and the figures read the same topics, and
        deserializing is most of what they cost: a topic's messages are deserialized once while
        all kept so far stay under ``CACHE_MESSAGES``; past that, for each call (the same
        messages), so that a long run's analysis holds one topic's messages at a time."""
        rows = self.data[topic]
        cache = self.__dict__.setdefault('_deserialized', {})
        done = cache.get(topic)
        if done is None:
            if sum(map(len, cache.values())) + len(rows) > self.CACHE_MESSAGES:
                msg_type = self.topic_types[topic]
                return [(t, deserialize_message(raw, msg_type)) for t, raw in rows]
            done = cache[topic] = []
        if len(done) < len(rows):
            msg_type = self.topic_types[topic]
            done.extend((t, deserialize_message(raw, msg_type)) for t, raw in rows[len(done):])
        return done

    def type_names(self) -> dict[str, str]:
        return {topic: ros_type_name(msg_type) for topic, msg_type in self.topic_types.items()}

    def count(self) -> dict[str, int]:
        return {t: len(v) for t, v in self.data.items()}

    def write_bag(self, folder: Path) -> Path:
        """Write a rosbag2 folder (metadata.yaml + MCAP, ROS 2 CDR) with every topic in memory."""
        bag = BagStream(folder, self.type_names())
        for topic in self.topic_types:
            for t, raw in self.data[topic]:
                bag.write(topic, t, raw)
        return bag.close()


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
        self.record(topic, self._now, raw)
