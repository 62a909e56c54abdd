"""Read a run's rosbag2 folder back as rclpy messages, for analysis and plots.

:func:`open_bag` returns a :class:`BagMessages`: a callable
``messages(topic) -> [(t_ns, msg)]`` with the same contract as
:meth:`Recorder.messages` (receive time in ns, an rclpy message object), so
``analysis.transport_series(bag, scenario, arms)`` and the plot functions
work on a bag exactly as on a live recording.

The raw CDR of every message is read once (rosbags, MCAP or sqlite3 storage)
and deserialized per call with ``rclpy.serialization.deserialize_message``;
the message class comes from the type name in the bag
(``geometry_msgs/msg/WrenchStamped`` -> ``geometry_msgs.msg.WrenchStamped``).

:func:`reindex` makes the bag folder of a run that died before closing its bag (no
``metadata.yaml``, an MCAP file without its summary) a whole rosbag2 folder again.

The scenario of a run is found through ``summary.json`` in the bag's parent
folder (key ``scenario_file``; ``scenario_overrides`` too, if a summary has
them). The arms are read from the bag's topics (``/coop_teleop/arms/<arm>/...``).
"""

from __future__ import annotations

import importlib
import json
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

from rclpy.serialization import deserialize_message

from coop_teleop_msgs import topics

if TYPE_CHECKING:
    from coop_teleop_description.scenario_model import Scenario

ARM_PREFIX = f'{topics.PREFIX}/arms/'


def message_class(type_name: str) -> type:
    """The rclpy class of a ROS 2 type name: 'std_msgs/msg/Float64MultiArray' -> the class."""
    parts = type_name.split('/')
    if len(parts) != 3 or parts[1] != 'msg':
        raise ValueError(f'not a ROS 2 message type name: {type_name!r}')
    module = importlib.import_module(f'{parts[0]}.msg')
    return getattr(module, parts[2])


class BagMessages:
    """A rosbag2 folder, read into memory as raw CDR; call it with a topic to get messages."""

    def __init__(self, path: str | Path) -> None:
        from rosbags.rosbag2 import Reader
        self.path = Path(path)
        if self.path.is_file():                    # metadata.yaml or the .mcap itself
            self.path = self.path.parent
        if not (self.path / 'metadata.yaml').exists():
            raise FileNotFoundError(f'{self.path} is not a rosbag2 folder (no metadata.yaml)')
        self.types: dict[str, str] = {}
        self.data: dict[str, list[tuple[int, bytes]]] = {}
        with Reader(self.path) as reader:
            for conn in reader.connections:
                self.types[conn.topic] = conn.msgtype
                self.data.setdefault(conn.topic, [])
            for conn, t_ns, raw in reader.messages():
                self.data[conn.topic].append((int(t_ns), bytes(raw)))
        for rows in self.data.values():
            rows.sort(key=lambda r: r[0])          # stable: keeps the recording order within a tick
        self._classes: dict[str, type] = {}

    def __call__(self, topic: str) -> list:
        """(receive time ns, message) of every message on ``topic`` ([] if the bag has none)."""
        rows = self.data.get(topic)
        if not rows:
            return []
        cls = self._classes.get(topic)
        if cls is None:
            cls = self._classes[topic] = message_class(self.types[topic])
        return [(t, deserialize_message(raw, cls)) for t, raw in rows]

    messages = __call__

    def topics(self) -> list[tuple[str, str, int]]:
        """(topic, type name, message count) of every topic in the bag, sorted by name."""
        return [(t, self.types[t], len(self.data[t])) for t in sorted(self.types)]

    def count(self) -> dict[str, int]:
        return {t: len(rows) for t, rows in self.data.items()}

    def arms(self) -> list[str]:
        """Arm names seen in the bag's per-arm topics, in first-seen (sorted-topic) order."""
        out = []
        for topic in sorted(self.types):
            if topic.startswith(ARM_PREFIX):
                arm = topic[len(ARM_PREFIX):].split('/')[0]
                if arm and arm not in out:
                    out.append(arm)
        return out

    def summary(self) -> dict | None:
        """The run's summary.json beside the bag folder, or None."""
        path = self.path.parent / 'summary.json'
        if not path.exists():
            return None
        return json.loads(path.read_text())

    def scenario(self, scenario: str | Path | None = None, overrides: list[str] | None = None) -> Scenario:
        """The run's typed scenario: ``scenario`` if given, else summary.json's ``scenario_file``.

        The runner does not store its ``--set`` overrides in summary.json (yet);
        when a summary has ``scenario_overrides`` they are applied, otherwise
        the scenario is loaded as it is on disk.
        """
        from coop_teleop_description.scenario import ScenarioError, load_scenario
        summary = self.summary() or {}
        if scenario is None:
            scenario = summary.get('scenario_file')
            if not scenario:
                raise ScenarioError(f'no summary.json with "scenario_file" beside {self.path}: '
                                    'pass the scenario explicitly (--scenario)')
            if overrides is None:
                overrides = [o for o in summary.get('scenario_overrides') or [] if o]
        return load_scenario(str(scenario), list(overrides or []))

    def arms_for(self, scenario: Scenario) -> list[str]:
        """The bag's arms, in the scenario's order (the analysis indexes ``scenario.arms`` by position)."""
        from coop_teleop_slave.reflection import slave_arms
        found = self.arms()
        order = [a for a, _ in slave_arms(scenario)]
        ordered = [a for a in order if a in found]
        return ordered + [a for a in found if a not in ordered]


def open_bag(path: str | Path) -> BagMessages:
    """A run's bag folder (or its metadata.yaml/.mcap) as a ``messages(topic)`` callable."""
    return BagMessages(path)


def mcap_records(path: str | Path):
    """(topic, type name, log time ns, CDR bytes) of every message of an MCAP file, in file
    order, up to its last complete record: an unclosed file (a killed writer) ends early,
    not in an error. The open chunk of a killed writer is lost, the chunks before it are read."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    with open(path, 'rb') as f:
        records = StreamReader(f, emit_chunks=False).records
        while True:
            try:
                rec = next(records)
            except StopIteration:
                return
            except (McapError, EOFError):     # the end of an unclosed file: a record cut short
                return
            if isinstance(rec, Schema):
                schemas[rec.id] = rec.name
            elif isinstance(rec, Channel):
                channels[rec.id] = (rec.topic, schemas[rec.schema_id])
            elif isinstance(rec, Message):
                topic, type_name = channels[rec.channel_id]
                yield topic, type_name, rec.log_time, rec.data


def reindex(path: str | Path) -> dict[str, int]:
    """Rewrite a bag folder whose writer died before closing it as a whole rosbag2 folder
    (metadata.yaml + an indexed MCAP file), from what its MCAP file holds (:func:`mcap_records`);
    the message count per topic. A folder that has a ``metadata.yaml`` is left as it is."""
    from .recorder import BagStream
    folder = Path(path)
    if folder.is_file():
        folder = folder.parent
    if (folder / 'metadata.yaml').exists():
        raise FileExistsError(f'{folder} has a metadata.yaml: it was closed, nothing to reindex')
    files = sorted(folder.glob('*.mcap'))
    if len(files) != 1:
        raise FileNotFoundError(f'{folder}: expected one .mcap file, found {len(files)}')
    # the type of each topic is in its channel's schema: read it once before writing
    types = {topic: type_name for topic, type_name, _, _ in mcap_records(files[0])}
    tmp = folder.parent / f'.{folder.name}.reindex' / folder.name      # the same name: metadata.yaml names the file
    bag, counts = BagStream(tmp, types), dict.fromkeys(types, 0)
    try:
        for topic, _, t_ns, raw in mcap_records(files[0]):
            bag.write(topic, t_ns, raw)
            counts[topic] += 1
    finally:
        bag.close()
    shutil.rmtree(folder)
    tmp.rename(folder)
    tmp.parent.rmdir()
    return counts
