"""Channel relay node: carries the master<->slave streams through the link models.

One :class:`~coop_teleop_channel.link.Link` per direction carries every
stream of that direction (velocity, grasp force, energy one way; reflected
force and energy the other), so a burst of loss or an outage hits all of them
together, as on a real network. Messages are relayed as serialized bytes
(``raw=True``): the relay never decodes, changes or invents a payload.

Time: in lockstep mode a message the master or the slave tank sent at its sample of
tick t_k is booked into the link at t_k, in the order the ROS-free loop sends
(``topics.SEND_ORDER``), once the relay holds everything the sender's manifest of
that tick lists (:mod:`coop_teleop_runtime.lockstep`). ``/clock`` t_{k+1} is handled once
tick t_k of every live sender is booked: the relay then delivers every message whose
delay has elapsed by t_{k+1}, publishes what it delivered (``lockstep/relay_delivered``)
and then ``lockstep/relay_done`` = t_{k+1}. So the effective delay is the configured
delay rounded up to whole samples with a minimum of one sample, whatever the load.
With ``poll_period_s`` > 0 the relay instead books messages as they come and polls on
a timer of the node's clock (real-time mode).
"""

from __future__ import annotations

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from coop_teleop_description.scenario import ScenarioError, load_scenario
from coop_teleop_description.scenario_model import Scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import BadMessage, clock_msg, time_ns
from coop_teleop_runtime.lockstep import (TIMEOUT_S, Liveliness, RunningTime, digest, manifest_from_msg, manifest_msg,
                                       wall_timer)
from coop_teleop_runtime.node_support import (RejectionCounter, announce_ready_when_matched,
                                           declare_scenario_parameters, run_node)

from .link import Link, LinkConfig

DIRECTIONS = ('master_to_slave', 'slave_to_master')


def links_from_scenario(sc: Scenario) -> dict[str, Link]:
    """One seeded link model per direction from the scenario's typed ``channel`` section."""
    links = {}
    for i, direction in enumerate(DIRECTIONS):
        try:
            links[direction] = Link(LinkConfig.from_section(getattr(sc.channel, direction), sc.seed * 1000 + i))
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f'channel.{direction}: {exc}') from exc
    return links


class SenderBook:
    """One sender's messages of the current tick and its manifests, until they are booked."""

    def __init__(self, direction: str) -> None:
        self.names = [t.rsplit('/', 1)[1] for t in topics.MANIFEST_TOPICS[direction]]
        self.pending: list[tuple[str, int, bytes]] = []      # (payload name, digest, raw), as received
        self.manifests: dict[int, list[list[int]]] = {}
        self.booked_through = -1                               # newest tick booked
        self.peer = Liveliness()

    def complete(self, t: int) -> list[tuple[str, bytes]] | None:
        """The messages of tick t in send order, taken from pending, if all are in; else None."""
        wanted = [(name, d) for name, digests in zip(self.names, self.manifests[t]) for d in digests]
        rest, out = list(self.pending), []
        for name, d in wanted:
            i = next((i for i, (n, dd, _) in enumerate(rest) if n == name and dd == d), None)
            if i is None:
                return None
            out.append((name, rest.pop(i)[2]))
        self.pending = rest
        del self.manifests[t]
        self.booked_through = t
        return out


class RelayNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('relay', **kwargs)
        path, overrides = declare_scenario_parameters(self)
        self.scenario = load_scenario(path, overrides)
        self.poll_period_s = float(self.declare_parameter('poll_period_s', 0.0).value)
        self.links = links_from_scenario(self.scenario)
        self.now_ns = 0
        self.pubs = {}
        for direction, name, src, dst in topics.relay_routes():
            msg_type = topics.PAYLOAD_TYPES[name]
            self.pubs[(direction, name)] = self.create_publisher(msg_type, dst, topics.PUBLISH_QOS)
            self.create_subscription(msg_type, src, lambda raw, d=direction, n=name: self._on_message(d, n, raw),
                                     topics.CONTROL_QOS, raw=True)
        self.done_pub = self.create_publisher(Clock, topics.RELAY_DONE, topics.PUBLISH_QOS)
        self.rejections = RejectionCounter(self)
        self.books = {d: SenderBook(d) for d in DIRECTIONS}
        self._due: tuple[int, float] | None = None     # a /clock waiting for the senders: (t, since)
        self._running = RunningTime()
        self._handled = False                          # a /clock was handled
        self._delivered = None                         # manifest of the newest tick handled
        if self.poll_period_s > 0.0:
            self.create_timer(self.poll_period_s, self._on_timer)
        else:
            self.delivered_pub = self.create_publisher(Float64MultiArray, topics.RELAY_DELIVERED, topics.PUBLISH_QOS)
            for d, book in self.books.items():
                self.create_subscription(Float64MultiArray, topics.SENT_MANIFEST[d],
                                         lambda m, d=d: self._on_sent(d, m), topics.CONTROL_QOS,
                                         event_callbacks=book.peer.callbacks())
            self.create_subscription(Clock, topics.CLOCK, self._on_clock, topics.CONTROL_QOS)
            wall_timer(self, 0.05, self._try_clock)
        announce_ready_when_matched(self, 'relay', self.scenario)

    def _on_message(self, direction: str, name: str, raw: bytes) -> None:
        if self.poll_period_s > 0.0:
            self.now_ns = self.get_clock().now().nanoseconds
            self.links[direction].send(self._link_time(direction, self.now_ns), (name, raw))
            return
        self.books[direction].pending.append((name, digest(raw), raw))
        self._book(direction)

    def _on_sent(self, direction: str, msg: Float64MultiArray) -> None:
        book = self.books[direction]
        try:
            t, lists = manifest_from_msg(msg, len(book.names))
        except BadMessage as exc:
            self.rejections.reject('bad_manifest', str(exc))
            return
        if t > book.booked_through:
            book.manifests[t] = lists
            self._book(direction)

    def _book(self, direction: str) -> None:
        """Book every tick of this sender whose messages are all in, oldest first."""
        book = self.books[direction]
        while book.manifests:
            t = min(book.manifests)
            messages = book.complete(t)
            if messages is None:
                break
            for item in messages:
                self.links[direction].send(max(t, self.now_ns), item)
        self._try_clock()

    def _link_time(self, direction: str, t: int) -> int:
        """``t``, or the link's own newer time: a manifest of a tick ahead of the relay's clock (a
        sender of another graph on this DDS domain) has moved the link on, and a link's time never
        goes back. Counted (``ahead_of_clock``) when it does not equal ``t``."""
        link_now = self.links[direction].now_ns
        if link_now is None or link_now <= t:
            return t
        self.rejections.reject('ahead_of_clock', f'{direction}: booked at {link_now * 1e-9:.3f} s, after the '
                               f'relay clock {t * 1e-9:.3f} s (a manifest of a later tick came first)')
        return link_now

    def _flush(self, direction: str) -> None:
        """Book what a sender's manifests do not account for (a foreign publisher, a timed-out
        tick) at the newest tick handled, as it came."""
        book = self.books[direction]
        for name, _, raw in book.pending:
            self.links[direction].send(self._link_time(direction, self.now_ns), (name, raw))
        book.pending = []
        for old in [s for s in book.manifests if s <= self.now_ns]:
            del book.manifests[old]

    def _deliver(self, now_ns: int) -> list[list[int]]:
        delivered = {dst: [] for dst in topics.MANIFEST_TOPICS['delivered']}
        for direction, link in self.links.items():
            for name, raw in link.poll(self._link_time(direction, now_ns)):
                self.pubs[(direction, name)].publish(raw)
                delivered[topics.channel_topic(topics.SLAVE_RX if direction == 'master_to_slave'
                                               else topics.MASTER_RX, name)].append(digest(raw))
        return list(delivered.values())

    def _on_clock(self, msg: Clock) -> None:
        t = time_ns(msg.clock)
        if t < self.now_ns or (self._due is not None and t <= self._due[0]):
            return  # a repeated tick, or one already waiting
        if self._handled and t == self.now_ns:
            self.delivered_pub.publish(self._delivered)   # the plant repeats a tick: say it again
            self.done_pub.publish(clock_msg(t))
            return
        # a newer tick while one waits (the plant held it): the wait goes on from when it began
        self._due = (t, self._running.now() if self._due is None else self._due[1])
        self._try_clock()

    def _try_clock(self) -> None:
        """Handle the waiting /clock once every live sender's previous tick is booked."""
        now = self._running.now()         # read on every timer call, waiting or not (see RunningTime)
        if self._due is None:
            return
        t, since = self._due
        late = [d for d, book in self.books.items()
                if self._handled and book.peer.alive and book.booked_through < self.now_ns]
        if late and now - since < TIMEOUT_S:
            return
        for d in late:
            self.rejections.reject('lockstep_timeout', f'{d}: tick {self.now_ns * 1e-9:.3f} s not complete '
                                   f'after {TIMEOUT_S:.1f} s: booked as it came')
        for d in self.books:
            self._flush(d)
        self._due = None
        self._handled = True
        self.now_ns = t
        self._delivered = manifest_msg(t, self._deliver(t))
        self.delivered_pub.publish(self._delivered)
        self.done_pub.publish(clock_msg(t))

    def _on_timer(self) -> None:
        self.now_ns = self.get_clock().now().nanoseconds
        self._deliver(self.now_ns)

    def stats(self) -> dict:
        return {d: link.stats.as_dict() for d, link in self.links.items()}


def main(args=None) -> None:
    run_node(RelayNode, args)


if __name__ == '__main__':
    main()
