"""Small pieces every coop_teleop node shares: scenario parameters, rejection counters."""

from __future__ import annotations

import time
from collections import Counter

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node


def declare_scenario_parameters(node: Node) -> tuple[str, list[str]]:
    """Declare ``scenario_file`` and ``scenario_overrides`` and return their values.

    Every node reads its section of the same scenario file, so one file
    configures the whole graph whether it runs in one process or many.
    """
    node.declare_parameter('scenario_file', '', ParameterDescriptor(
        description='scenario YAML (a path, or a name under config/scenarios)', read_only=True))
    node.declare_parameter('scenario_overrides', [''], ParameterDescriptor(
        description='key.sub=value overrides applied to the scenario', read_only=True))
    path = node.get_parameter('scenario_file').get_parameter_value().string_value
    overrides = [s for s in node.get_parameter('scenario_overrides').get_parameter_value().string_array_value if s]
    if not path:
        raise SystemExit(f'{node.get_name()}: parameter scenario_file is required '
                         '(e.g. --ros-args -p scenario_file:=onedof_case2)')
    return path, overrides


class RejectionCounter:
    """Counts rejected inputs by reason and logs once per burst, not per message.

    A burst is a run of rejections with gaps shorter than ``quiet_s`` (wall
    time); its first rejection is logged at once, and the count of the burst
    is logged when the next burst starts or at :meth:`summary`.
    """

    def __init__(self, node: Node, quiet_s: float = 1.0) -> None:
        self._node = node
        self._quiet = quiet_s
        self.counts: Counter[str] = Counter()
        self._last: dict[str, float] = {}
        self._burst: Counter[str] = Counter()

    def reject(self, reason: str, detail: str = '') -> None:
        now = time.monotonic()
        self.counts[reason] += 1
        last = self._last.get(reason)
        if last is None or now - last > self._quiet:
            if self._burst[reason] > 1:
                self._node.get_logger().warning(
                    f'previous burst of {reason!r}: {self._burst[reason]} rejections')
            self._burst[reason] = 0
            self._node.get_logger().warning(f'rejected input ({reason}): {detail}')
        self._burst[reason] += 1
        self._last[reason] = now

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def as_dict(self) -> dict[str, int]:
        return dict(self.counts)


def spin_until(executor, context, done=None) -> None:
    """Spin an executor until shutdown or ``done()``; wakes at least every 0.1 s."""
    import rclpy
    while rclpy.ok(context=context) and not (done is not None and done()):
        executor.spin_once(timeout_sec=0.1)


def run_node(factory, args=None, done=None, on_exit=None) -> None:
    """The ``main`` of every coop_teleop executable: init, build, spin, clean up.

    Uses rclpy's EventsExecutor (several times faster than the
    SingleThreadedExecutor for this graph); ``spin_once`` in a loop so an idle
    node does not keep a core busy. ``done(node)`` ends the loop (the plant
    when its run is over); ``on_exit(node)`` runs before the node is destroyed.
    """
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        executor = EventsExecutor()
        executor.add_node(node)
        spin_until(executor, node.context, (lambda: done(node)) if done else None)
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()


def declare_runtime_parameters(node: Node, values: dict, apply) -> None:
    """Declare parameters that may change while the graph runs, validated on every set.

    ``values`` maps parameter name -> initial value; ``apply(name, value)``
    applies one change and raises ValueError (with the reason) to refuse it,
    in which case nothing of that request is applied.
    """
    from rcl_interfaces.msg import SetParametersResult
    for name, value in values.items():
        node.declare_parameter(name, value, ParameterDescriptor(description='changeable at run time'))

    def on_set(params):
        for p in params:
            if p.name in values:
                try:
                    apply(p.name, p.value, dry_run=True)
                except (TypeError, ValueError) as exc:
                    return SetParametersResult(successful=False, reason=f'{p.name}: {exc}')
        for p in params:
            if p.name in values:
                apply(p.name, p.value, dry_run=False)
                node.get_logger().info(f'parameter {p.name} set to {p.value!r}')
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


class PeerWatch:
    """Notices, through QoS liveliness events, when the publishers a node depends on die.

    Every coop_teleop publisher offers AUTOMATIC liveliness with the lease of
    :data:`coop_teleop_msgs.topics.LIVELINESS_LEASE_S` (the DDS participant asserts it,
    whatever the Python code is doing), so a process that is killed is declared
    not alive one lease after its last assertion, and a node destroyed in the same
    process at once. ``callbacks(label)`` gives the ``event_callbacks`` for a
    subscription the node already has; ``probe(label, topic, type)`` adds a
    subscription whose only purpose is the liveliness of that topic's publishers
    (its messages are ignored). ``alive(label)`` is False from the moment the
    publishers of that label are gone until one of them is back; every change is
    logged once and kept in ``events`` as (monotonic wall time, label, alive
    count), for the detection times. ``on_change(label, alive)`` is called
    after each change.
    """

    def __init__(self, node: Node, on_change=None) -> None:
        self._node = node
        self._on_change = on_change
        self._alive: dict[str, int] = {}
        self._seen: set[str] = set()
        self.events: list[tuple[float, str, int]] = []

    def callbacks(self, label: str):
        from rclpy.event_handler import SubscriptionEventCallbacks
        self._alive.setdefault(label, 0)
        return SubscriptionEventCallbacks(liveliness=lambda info, label=label: self._changed(label, info))

    def probe(self, label: str, topic: str, msg_type) -> None:
        from . import topics
        self._node.create_subscription(msg_type, topic, lambda msg: None, topics.CONTROL_QOS,
                                       event_callbacks=self.callbacks(label), raw=True)

    def _changed(self, label: str, info) -> None:
        was = self._alive.get(label, 0) > 0
        self._alive[label] = int(info.alive_count)
        now_alive = info.alive_count > 0
        if now_alive:
            self._seen.add(label)
        if now_alive == was:
            return
        self.events.append((time.monotonic(), label, int(info.alive_count)))
        log = self._node.get_logger()
        if now_alive:
            log.info(f'publisher of {label} alive ({info.alive_count})')
        else:
            log.error(f'publisher of {label} lost (liveliness): going to the safe state')
        if self._on_change is not None:
            self._on_change(label, now_alive)

    def alive(self, label: str) -> bool:
        return self._alive.get(label, 0) > 0

    def lost(self, label: str) -> bool:
        """True once the label's publishers had been alive and are gone (not before they first appear)."""
        return label in self._seen and not self.alive(label)
