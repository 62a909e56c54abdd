"""Channel relay node: carries the master<->slave streams through the link models.

One :class:`~coop_teleop_channel.link.Link` per direction carries every
stream of that direction (velocity, grasp force, energy one way; reflected
force and energy the other), so a burst of loss or an outage hits all of them
together, as on a real network. Messages are relayed as serialized bytes
(``raw=True``): the relay never decodes, changes or invents a payload.

Time: in lockstep mode each ``/clock`` tick t_k delivers every message whose
delay has elapsed by t_k and then publishes ``lockstep/relay_done`` = t_k.
A message received after the relay handled tick t_k is first eligible at
t_{k+1}, so the effective delay is the configured delay rounded up to whole
samples with a minimum of one sample. With ``poll_period_s`` > 0 the relay
instead polls on a timer of the node's clock (real-time mode).
"""

from __future__ import annotations

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from coop_teleop_description.scenario import ScenarioError, load_scenario
from coop_teleop_description.scenario_model import typed_scenario
from coop_teleop_msgs import topics
from coop_teleop_msgs.convert import clock_msg, time_ns
from coop_teleop_msgs.node_support import declare_scenario_parameters, run_node

from .link import Link, LinkConfig

DIRECTIONS = ('master_to_slave', 'slave_to_master')


def links_from_scenario(scenario) -> dict[str, Link]:
    """One seeded link model per direction from the scenario's typed ``channel`` section."""
    sc = typed_scenario(scenario)
    links = {}
    for i, direction in enumerate(DIRECTIONS):
        try:
            links[direction] = Link(LinkConfig.from_section(getattr(sc.channel, direction), sc.seed * 1000 + i))
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f'channel.{direction}: {exc}') from exc
    return links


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
        if self.poll_period_s > 0.0:
            self.create_timer(self.poll_period_s, self._on_timer)
        else:
            self.create_subscription(Clock, topics.CLOCK, self._on_clock, topics.CONTROL_QOS)

    def _on_message(self, direction: str, name: str, raw: bytes) -> None:
        if self.poll_period_s > 0.0:
            self.now_ns = self.get_clock().now().nanoseconds
        self.links[direction].send(self.now_ns, (name, raw))

    def _deliver(self, now_ns: int) -> None:
        for direction, link in self.links.items():
            for name, raw in link.poll(now_ns):
                self.pubs[(direction, name)].publish(raw)

    def _on_clock(self, msg: Clock) -> None:
        t = time_ns(msg.clock)
        if t < self.now_ns:
            return  # a repeated tick
        self.now_ns = t
        self._deliver(t)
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
