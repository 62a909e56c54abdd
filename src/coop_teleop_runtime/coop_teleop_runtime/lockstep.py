"""Tick manifests: what took part in one lockstep tick, so that every message due at tick k
takes effect at tick k whatever the machine's load.

DDS keeps the order of one writer's messages on one topic, not across topics, and a
loaded machine reorders freely: a relay that booked messages as they came would book the
slave tank's reflected force of tick k at k + 1 whenever ``/clock`` t_{k+1} overtook it,
and a master that ran on ``relay_done`` alone would miss an energy packet delivered with
it. So each side says what it published:

* the master and the slave tank, after their sample of tick k, publish a *sent manifest*
  (``lockstep/master_sent``, ``lockstep/slave_sent``) of what they sent towards the relay;
  the relay books a sender's messages of tick k into its link model, in the order the
  ROS-free loop sends them (``topics.SEND_ORDER``), once it holds all of them, and handles
  ``/clock`` t_{k+1} only once it has booked tick k of every sender that is alive;
* the relay, at tick k, publishes a *delivered manifest* (``lockstep/relay_delivered``)
  of what it delivered, before ``relay_done``; the master, the arm controllers and the
  slave tank run their sample of tick k only once they hold everything listed for their
  topics.

A message is named by the CRC-32 of its serialized (CDR) bytes, the bytes the relay
forwards unchanged, so a foreign publisher's message on the same topic (a forged energy
packet) never counts for a relayed one. Nobody can run ahead either: the relay delivers
tick k + 1 only after every sender's tick k, which each sender publishes only after its
sample of tick k.

A manifest is a ``std_msgs/Float64MultiArray``: ``[stamp_s, n_1, crc_1 ..., n_2, crc_2 ...]``,
one count and that many CRCs (exact in float64) per topic, in the manifest's topic order
(``topics.MANIFEST_TOPICS``). Waiting is bounded: a peer whose liveliness is lost (or that
never appeared) is not waited for, and after ``timeout_s`` of wall time (:class:`RunningTime`:
a stall of the whole machine does not count; on timers of the steady clock, since sim time
stands still while a tick waits) the tick goes on without what is missing, counted as a
``lockstep_timeout`` rejection (the graph then degrades to the timing of DDS, it never
freezes).
"""

from __future__ import annotations

import time
import zlib
from collections import Counter

from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray

from coop_teleop_msgs.convert import BadMessage

# wall time a tick waits for what a manifest lists (or for a live sender's manifest)
TIMEOUT_S = 1.0
# a gap longer than this between two readings of a RunningTime counts as this much
STALL_CAP_S = 0.25


class RunningTime:
    """Wall time [s] this process was able to run, for timeouts that must not fire because the
    machine stalled: read often (a node's periodic timer), a gap longer than ``cap_s`` between
    two readings counts as ``cap_s``. A peer that is really gone still times out (the reader
    keeps running); a machine that froze every process for seconds times nobody out."""

    def __init__(self, cap_s: float = STALL_CAP_S) -> None:
        self.cap_s = cap_s
        self._last = time.monotonic()
        self._total = 0.0

    def now(self) -> float:
        t = time.monotonic()
        self._total += min(t - self._last, self.cap_s)
        self._last = t
        return self._total


def digest(raw: bytes) -> int:
    """The name of a serialized message in a manifest: CRC-32 of its CDR bytes."""
    return zlib.crc32(raw)


def manifest_msg(t_ns: int, lists) -> Float64MultiArray:
    """Manifest of tick ``t_ns``: ``lists[i]`` holds the digests of topic i (manifest order)."""
    data = [t_ns * 1e-9]
    for digests in lists:
        data.append(float(len(digests)))
        data.extend(float(d) for d in digests)
    return Float64MultiArray(data=data)


def manifest_from_msg(msg: Float64MultiArray, n_topics: int) -> tuple[int, list[list[int]]]:
    """(t_ns, digests per topic) of a manifest; BadMessage if it is not one of n_topics topics."""
    data = list(msg.data)
    try:
        t_ns = int(round(data[0] * 1e9))
        lists, i = [], 1
        for _ in range(n_topics):
            n = int(data[i])
            if n < 0 or data[i] != n:
                raise ValueError
            lists.append([int(d) for d in data[i + 1:i + 1 + n]])
            if len(lists[-1]) != n:
                raise ValueError
            i += 1 + n
        if i != len(data) or t_ns < 0:
            raise ValueError
    except (IndexError, ValueError, OverflowError):
        raise BadMessage(f'not a lockstep manifest of {n_topics} topics: {data[:8]}...') from None
    return t_ns, lists


def wall_timer(node, period_s: float, callback):
    """A timer on the steady (wall) clock: a node on sim time would otherwise fire its timers
    only while sim time advances, and sim time stands still while a tick waits."""
    from rclpy.clock import Clock, ClockType
    return node.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


def publish_counted(pub, msg) -> int:
    """Publish ``msg`` serialized and return its digest, for the sender's manifest."""
    raw = serialize_message(msg)
    pub.publish(raw)
    return digest(raw)


class Liveliness:
    """Whether a manifest publisher is alive (QoS liveliness): only a live peer is waited for."""

    def __init__(self) -> None:
        self.count = 0

    def callbacks(self):
        from rclpy.event_handler import SubscriptionEventCallbacks

        def changed(info) -> None:
            self.count = int(info.alive_count)
        return SubscriptionEventCallbacks(liveliness=changed)

    @property
    def alive(self) -> bool:
        return self.count > 0


class DeliveryGate:
    """Consumer side: a sample of tick k runs once everything the relay delivered at k for
    this node's topics has arrived.

    ``topics_`` are the relay output topics this node takes (a subset of
    ``topics.MANIFEST_TOPICS['delivered']``); their subscriptions must be raw and call
    :meth:`take`, which counts the message and returns it deserialized. ``retry`` is called
    when something the gate waited for came (a manifest) or a wait timed out, so the node
    tries its sample again. ``enabled`` False (wall-clock mode) lets every tick through.
    """

    def __init__(self, node, topics_: list[str], retry, enabled: bool, rejections,
                 timeout_s: float = TIMEOUT_S) -> None:
        from coop_teleop_msgs import topics
        self._all = topics.MANIFEST_TOPICS['delivered']
        self._index = {name: self._all.index(name) for name in topics_}
        self._types = {name: topics.type_of(name) for name in topics_}
        self.enabled = enabled
        self._retry = retry
        self._rejections = rejections
        self._timeout_s = timeout_s
        self._held: Counter = Counter()                 # (topic, digest) arrived, not yet accounted
        self._manifests: dict[int, list[tuple[str, int]]] = {}
        self._waiting: tuple[int, float] | None = None  # (tick, running time it began to wait)
        self.relay = Liveliness()
        self._running = RunningTime()
        if enabled:
            node.create_subscription(Float64MultiArray, topics.RELAY_DELIVERED, self._on_manifest,
                                     topics.CONTROL_QOS, event_callbacks=self.relay.callbacks())
            wall_timer(node, 0.05, self._on_timer)

    def take(self, topic: str, raw: bytes):
        """Count a raw message of ``topic`` as arrived; return it deserialized."""
        if self.enabled:
            self._held[(topic, digest(raw))] += 1
        return deserialize_message(raw, self._types[topic])

    def _on_manifest(self, msg: Float64MultiArray) -> None:
        try:
            t, lists = manifest_from_msg(msg, len(self._all))
        except BadMessage as exc:
            self._rejections.reject('bad_manifest', str(exc))
            return
        self._manifests[t] = [(name, d) for name, i in self._index.items() for d in lists[i]]
        self._retry()

    def _on_timer(self) -> None:
        now = self._running.now()         # read on every timer call, waiting or not (see RunningTime)
        if self._waiting is not None and now - self._waiting[1] >= self._timeout_s:
            self._retry()

    def ready(self, t: int, skip=lambda topic: False) -> bool:
        """May the sample of tick ``t`` run? ``skip(topic)``: a topic not to wait for (guarded, untrusted)."""
        if not self.enabled or not self.relay.alive:
            return True
        listed = self._manifests.get(t)
        if listed is not None:
            need = Counter(item for item in listed if not skip(item[0]))
            if all(self._held[item] >= n for item, n in need.items()):
                return True
        now = self._running.now()
        if self._waiting is None or self._waiting[0] != t:
            self._waiting = (t, now)
        if now - self._waiting[1] < self._timeout_s:
            return False
        self._rejections.reject('lockstep_timeout', f'tick {t * 1e-9:.3f} s: ran without '
                                + ('the relay\'s manifest' if listed is None else 'every delivered message'))
        return True

    def ran(self, t: int) -> None:
        """The sample of tick ``t`` ran: forget what arrived and the manifests up to ``t``.

        Nothing of tick t + 1 can be held yet (the relay delivers it only after this node's
        tick t reached it, directly or through the slave tank), so what is left over came from
        a foreign publisher or a tick that timed out."""
        if not self.enabled:
            return
        self._held.clear()
        for old in [s for s in self._manifests if s <= t]:
            del self._manifests[old]
        self._waiting = None
