"""Small pieces every coop_teleop node shares: scenario parameters, rejection counters."""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Mapping

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from .tunable import Tunable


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


def shut_down(context, nodes=()) -> None:
    """Destroy ``nodes`` and shut ``context`` down. The DDS participant of a context lives until
    its last node is destroyed, shutdown or not: a process that goes on after a graph (a test
    worker, a sweep) would otherwise keep every graph's participant, discoverable on its domain."""
    import rclpy
    for node in list(nodes):
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def spin_until(executor, context, done=None) -> None:
    """Spin an executor until shutdown or ``done()``; wakes at least every 0.1 s."""
    import rclpy
    while rclpy.ok(context=context) and not (done is not None and done()):
        executor.spin_once(timeout_sec=0.1)


class StopSignals:
    """SIGINT and SIGTERM as a request to stop, not an exception.

    While installed (a context manager, main thread only: elsewhere it does nothing) each of
    the two signals only records its name in :attr:`received` (the first one wins); the spin
    loop polls it. rclpy's own handlers are not used: they shut the context down under the
    running callbacks (a publish from one then fails with "publisher's context is invalid")
    and make the executor raise ``ExternalShutdownException``, so a node could not send its
    last safe command. The previous handlers are restored on leaving.
    """

    SIGNALS = ('SIGINT', 'SIGTERM')

    def __init__(self) -> None:
        self.received: str | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame) -> None:
        import signal
        if self.received is None:
            self.received = signal.Signals(signum).name

    def __enter__(self) -> 'StopSignals':
        import signal
        import threading
        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                sig = getattr(signal, name)
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        import signal
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


def _configuration_errors() -> tuple[type[BaseException], ...]:
    """What a node raises while it is built when its scenario or parameters cannot be used:
    a ScenarioError (a ValueError), a missing file, a parameter of the wrong type or value."""
    from rclpy.exceptions import ParameterException    # wrong type or value of a -p given at start
    return (ValueError, OSError, ParameterException)


EXIT_CONFIG_ERROR = 2   # the exit code of a node that could not be built from its scenario/parameters


def run_node(factory, args=None, done=None, on_exit=None) -> None:
    """The ``main`` of every coop_teleop executable: init, build, spin, stop cleanly.

    Uses rclpy's EventsExecutor (several times faster than the
    SingleThreadedExecutor for this graph); ``spin_once`` in a loop so an idle
    node does not keep a core busy. The loop ends when ``done(node)`` is true
    (the plant when its run is over) or on SIGINT or SIGTERM (:class:`StopSignals`);
    every ending then takes the same path:

    1. spinning stops (no callback runs any more);
    2. ``on_exit(node)`` runs while the context is still valid, so it can still
       publish and wait for acknowledgements (the plant brakes the arms and flushes
       its publishers; a hardware bridge sends its hold reference here);
    3. the node is destroyed and rclpy shut down. This middleware teardown is bounded: the
       process ends at most :data:`~coop_teleop_runtime.exit_guard.TEARDOWN_TIMEOUT_S` later
       whatever the middleware does (:mod:`~coop_teleop_runtime.exit_guard` says why), so
       ``run_node`` is the last thing an executable's ``main`` does.

    Returns normally (exit code 0) when the run ended or a signal stopped it. A node that
    cannot be built from its scenario or parameters raises ``SystemExit`` with
    :data:`EXIT_CONFIG_ERROR` after one line on stderr naming the problem (no traceback).
    """
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    from .exit_guard import end_process_after
    node, guarded = None, False
    with StopSignals() as stop:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        try:
            try:
                node = factory()
            except SystemExit as exc:
                if isinstance(exc.code, int) or exc.code is None:
                    raise
                _config_error(sys.argv, str(exc.code))
            except _configuration_errors() as exc:
                _config_error(sys.argv, f'{type(exc).__name__}: {exc}')
            executor = EventsExecutor()
            executor.add_node(node)
            spin_until(executor, node.context,
                       lambda: stop.received is not None or (done is not None and done(node)))
            if stop.received is not None:
                node.get_logger().info(f'{stop.received}: stopping')
            if on_exit is not None:
                on_exit(node)
            guarded = end_process_after(code=0)
            executor.shutdown()
        finally:
            if node is not None:
                if not guarded:             # leaving on an error: bounded too, with its exit code
                    end_process_after(code=1)
                node.destroy_node()
            rclpy.try_shutdown()


def _config_error(argv, message: str) -> None:
    import os
    name = os.path.basename(argv[0]) if argv and argv[0] else 'node'
    print(f'{name}: error: {" ".join(message.split())}', file=sys.stderr)
    raise SystemExit(EXIT_CONFIG_ERROR)


def declare_runtime_parameters(node: Node, core: Tunable,
                               descriptions: Mapping[str, str] | None = None) -> None:
    """Declare the run-time parameters of a :class:`~coop_teleop_runtime.tunable.Tunable` core:
    every set is validated by the core before rclpy stores it and applied after.

    Each name of ``core.runtime_parameters()`` becomes a float parameter with the core's current
    value and a descriptor with ``descriptions[name]``. A set request (``ros2 param set``, the
    parameter services) goes through rclpy's three callbacks:

    * pre-set: an integer for one of these parameters becomes that float (``ros2 param set
      /master velocity_scale 1`` sets 1.0; ``-1`` is then refused by the core for its value);
    * on-set: the request is refused (``SetParametersResult(successful=False, reason=...)``) if a
      value is not a number ("velocity_scale: expects double, got string 'x'") or
      ``core.check_parameters`` refuses the batch (its reason, naming the key): rclpy then stores
      nothing and the core is not touched;
    * post-set: once rclpy has stored the values, ``core.apply_parameters`` applies the batch.

    A request of several parameters through ``set_parameters_atomically`` is one batch, applied
    all or none; rclpy's ``set_parameters`` (and its service) makes each parameter a request of
    its own. A value given at start (``-p name:=value``) is checked and applied the same way;
    one that is refused stops the node with its reason (ValueError).
    """
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.parameter import Parameter
    descriptions = descriptions or {}
    values = core.runtime_parameters()
    double, integer = Parameter.Type.DOUBLE, Parameter.Type.INTEGER

    def coerced(p: Parameter) -> Parameter:
        if p.name in values and p.type_ == integer:
            return Parameter(p.name, double, float(p.value))
        return p

    def changes(params) -> dict[str, float]:
        """The batch of this core's parameters in ``params``; ValueError for a value not a float."""
        out = {}
        for p in params:
            if p.name in values:
                if p.type_ != double:
                    raise ValueError(f'{p.name}: expects double, got {p.type_.name.lower()} {p.value!r}')
                out[p.name] = p.value
        return out

    for name, value in values.items():
        node.declare_parameter(name, float(value), ParameterDescriptor(
            description=descriptions.get(name, 'changeable at run time'), dynamic_typing=True))
    given = [p for p in (coerced(node.get_parameter(name)) for name in values)
             if p.type_ != double or p.value != values[p.name]]
    if given:
        try:
            core.apply_parameters(changes(given))
        except ValueError as exc:
            raise ValueError(f'parameter {exc}') from None
        node.set_parameters_atomically(given)      # the coerced values (before the callbacks below exist)

    def on_set(params) -> SetParametersResult:
        try:
            batch = changes(params)
            if batch:
                core.check_parameters(batch)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def post_set(params) -> None:
        batch = changes(params)
        if batch:
            core.apply_parameters(batch)
            node.get_logger().info(f'parameters set: {batch}')

    node.add_pre_set_parameters_callback(lambda params: [coerced(p) for p in params])
    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)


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
        from coop_teleop_msgs import topics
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


class PublisherGuard:
    """Whether the publishers of one guarded subscription are the allowed ones.

    Commands from an unexpected publisher are ignored when the scenario names the
    allowed ones (``security.allowed_publishers``, validated by
    :func:`coop_teleop_msgs.security.allowed_publishers`). rclpy Jazzy gives no publisher id
    with a sample (its MessageInfo has only timestamps and sequence numbers), so a sample
    cannot be attributed to the writer that sent it; the guard judges the topic instead
    (fail-safe). The topic is *trusted* when

    * every publisher the ROS graph lists on it (``get_publishers_info_by_topic``) belongs to
      an allowed node,
    * the subscription's matched-writer count (``get_publisher_count()``, DDS) is not larger
      than the number of allowed publishers the graph knows (a writer matched before the graph
      knows its node is not trusted yet), and
    * the guard has handled the matched event of the latest change of that count (a writer's
      samples are queued before the event of its leaving, so those taken after it left, while
      that event is still pending, find the count changed and are not let through).

    While the topic is not trusted every message on it is ignored, the allowed publisher's too,
    and counted in the node's :class:`RejectionCounter` as ``unexpected_publisher`` (logged once
    per burst, naming the foreign node(s)): the consumer behaves as if the command were absent
    and its own timeouts and safe state take over. The trust is evaluated on every matched event
    and, cheaply, on each message: the graph is only queried when the matched count changed since
    the last evaluation or, while untrusted, at most every ``recheck_s`` (wall). ``events`` keeps
    (monotonic wall time, trusted, foreign nodes) for each change of trust.

    A node name is no authentication: an intruder that takes an allowed name is trusted. The
    HMAC of the energy packets and SROS2 are the authentication.
    """

    REASON = 'unexpected_publisher'

    def __init__(self, node: Node, topic: str, allowed, recheck_s: float = 0.2) -> None:
        self._node = node
        self._rejections = node.rejections
        self.topic = topic
        self.allowed = tuple(allowed)
        self.recheck_s = float(recheck_s)
        self.subscription = None            # set once the subscription exists (guarded_subscription)
        self.trusted = False
        self.foreign: tuple[str, ...] = ()  # not-allowed publishers the graph listed at the last evaluation
        self.events: list[tuple[float, bool, tuple[str, ...]]] = []
        self._count = 0                     # matched writers at the last evaluation
        self._event_count = 0               # matched writers as of the last matched event handled
        self._checked_at = float('-inf')
        self._detail = f'{topic}: no publisher known yet'

    # ------------------------------------------------------------------ set-up
    def event_callbacks(self, others=None):
        """SubscriptionEventCallbacks with this guard's ``matched`` handler, plus those of ``others``
        (e.g. :meth:`PeerWatch.callbacks`: a subscription takes one such object)."""
        from rclpy.event_handler import SubscriptionEventCallbacks
        kwargs, theirs = {}, None
        if others is not None:
            kwargs = {k: getattr(others, k) for k in ('deadline', 'incompatible_qos', 'liveliness',
                                                      'message_lost', 'incompatible_type')}
            kwargs['use_default_callbacks'] = others.use_default_callbacks
            theirs = others.matched

        def matched(info) -> None:
            self.on_matched(info)
            if theirs is not None:
                theirs(info)
        return SubscriptionEventCallbacks(matched=matched, **kwargs)

    def wrap(self, callback):
        """The message callback, called only while the topic is trusted."""
        accept = self.accept

        def guarded(msg) -> None:
            if accept():
                callback(msg)
        return guarded

    # ------------------------------------------------------------------ checks
    def on_matched(self, info) -> None:
        self._event_count = int(info.current_count)
        self.evaluate()

    def accept(self) -> bool:
        """True if a message that arrives now may be used; else it is counted as rejected."""
        count = self.subscription.get_publisher_count()
        if count == self._count:
            if self.trusted:
                return True
            if time.monotonic() - self._checked_at >= self.recheck_s:
                self.evaluate(count)
        else:
            self.evaluate(count)
        if self.trusted:
            return True
        self._rejections.reject(self.REASON, self._detail)
        return False

    def evaluate(self, count: int | None = None) -> bool:
        """Query the ROS graph and decide whether the topic is trusted now."""
        from coop_teleop_msgs.security import UNKNOWN_NODE, name_allowed
        if count is None:
            count = self.subscription.get_publisher_count() if self.subscription is not None else self._event_count
        allowed_known, foreign = 0, []
        for info in self._node.get_publishers_info_by_topic(self.topic):
            if name_allowed(self.allowed, info.node_name, info.node_namespace):
                allowed_known += 1
            elif info.node_name == UNKNOWN_NODE:
                foreign.append('a node not yet known to the graph')
            else:
                foreign.append(info.node_namespace.rstrip('/') + '/' + info.node_name)
        trusted = not foreign and count <= allowed_known and count == self._event_count
        self._count, self._checked_at = count, time.monotonic()
        self.foreign = tuple(sorted(set(foreign)))
        if foreign:
            self._detail = (f'{self.topic}: publisher(s) not allowed: {", ".join(self.foreign)} '
                            f'(allowed: {", ".join(self.allowed)}); every sample on it is ignored '
                            'while they publish')
        else:
            self._detail = (f'{self.topic}: {count} matched writer(s), {allowed_known} known to be allowed '
                            f'({", ".join(self.allowed)}): waiting for the graph')
        if trusted != self.trusted:
            self.trusted = trusted
            self.events.append((self._checked_at, trusted, self.foreign))
            log = self._node.get_logger()
            if trusted:
                log.info(f'{self.topic}: only allowed publishers ({allowed_known}): accepting its messages')
            else:
                log.warning(f'ignoring {self._detail}')
        return trusted


def guard_untrusted(node: Node, topic: str) -> bool:
    """True while ``topic`` is guarded on ``node`` and not trusted (a foreign publisher is on it):
    its commands are ignored, so a node treats it like a publisher that is gone."""
    guard = getattr(node, 'publisher_guards', {}).get(topic)
    return guard is not None and not guard.trusted


def guarded_subscription(node: Node, scenario, msg_type, topic: str, callback, qos,
                         event_callbacks=None, **kwargs):
    """``node.create_subscription``, guarded by a :class:`PublisherGuard` when the typed scenario's
    ``security.allowed_publishers`` names ``topic``; otherwise exactly create_subscription
    (no guard object, no cost per message). Guards are kept in ``node.publisher_guards``."""
    from coop_teleop_msgs.security import allowed_publishers
    allowed = allowed_publishers(scenario).get(topic)
    if allowed is None:
        return node.create_subscription(msg_type, topic, callback, qos, event_callbacks=event_callbacks, **kwargs)
    guard = PublisherGuard(node, topic, allowed)
    sub = node.create_subscription(msg_type, topic, guard.wrap(callback), qos,
                                   event_callbacks=guard.event_callbacks(event_callbacks), **kwargs)
    guard.subscription = sub
    if not hasattr(node, 'publisher_guards'):
        node.publisher_guards = {}
    node.publisher_guards[topic] = guard
    return sub


def report_safe_states(node: Node, *machines) -> None:
    """Log every transition of the cores' SafeStateMachines once and publish it on /diagnostics
    (one publisher for the node; each status names the machine)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from coop_teleop_msgs import topics
    from coop_teleop_msgs.convert import safe_state_msg

    from .safe_state import SafeState
    pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.PUBLISH_QOS)

    def reporter(machine):
        def on_transition(tr) -> None:
            node.get_logger().info(f'{machine.name}: {tr.before.value} -> {tr.after.value} at t = '
                                   f'{tr.t_ns * 1e-9:.3f} s ({tr.reason})')
            pub.publish(safe_state_msg(machine.name, tr, tr.after is SafeState.RUNNING))
        return on_transition
    for machine in machines:
        machine.on_transition = reporter(machine)


def unmatched_endpoints(node: Node, key: str, arms, extra_readers: int = 0, skip=()) -> list[str]:
    """This node's endpoints on the lockstep path (:func:`topics.lockstep_links`, the node named
    by its graph ``key``) that have not matched their peers yet, described, e.g.
    ``'reads /coop_teleop/arms/left/effort_request: 0 of 1 writer(s)'``. Matched counts (DDS),
    not the ROS graph's: a volatile reader or writer delivers nothing before the match. Each
    writer of the node waits for every reader the links list, plus ``extra_readers`` on each
    topic a recorder records (``topics.graph_topics``: also the node's telemetry and
    diagnostics); each subscription of a topic it reads waits for its writer. Topics in
    ``skip`` are left out."""
    from coop_teleop_msgs import topics
    recorded = {t for t, _ in topics.graph_topics(list(arms))}
    links = topics.lockstep_links(list(arms))
    readers_of = {topic: len(readers) for topic, writer, readers in links if writer == key}
    pubs, subs = {topic: [] for topic in readers_of}, {topic: [] for topic, _, r in links if key in r}
    for pub in node.publishers:
        pubs.setdefault(pub.topic_name, []).append(pub)
    for sub in node.subscriptions:
        if sub.topic_name in subs:
            subs[sub.topic_name].append(sub)
    out = []
    for topic, mine in pubs.items():
        need = readers_of.get(topic, 0) + (extra_readers if topic in recorded else 0)
        have = min((p.get_subscription_count() for p in mine), default=0)
        if topic not in skip and need and (not mine or have < need):
            out.append(f'writes {topic}: {have} of {need} reader(s)')
    for topic, mine in subs.items():
        have = min((s.get_publisher_count() for s in mine), default=0)
        if topic not in skip and have < 1:
            out.append(f'reads {topic}: {have} of 1 writer(s)')
    return out


def announce_ready_when_matched(node: Node, key: str, scenario):
    """Publish the node's name on ``topics.READY`` (transient local) once every endpoint it has on
    the lockstep path has matched its peers (:func:`unmatched_endpoints`), checked every 50 ms on
    the steady clock; the plant's first tick waits for these reports (its ``expected_ready``).
    Only in lockstep (``use_sim_time``): on wall time nothing waits for it. The parameter
    ``extra_readers`` (0) names the readers beyond the graph's nodes each recorded topic has
    (1 for a recorder in another process). Returns the timer (None on wall time)."""
    from coop_teleop_msgs import topics
    from .lockstep import wall_timer
    from coop_teleop_msgs.security import scenario_arms
    arms = scenario_arms(scenario)
    extra = int(node.declare_parameter('extra_readers', 0, ParameterDescriptor(
        description='readers of each recorded topic beyond the graph (a recorder)', read_only=True)).value)
    if not node.get_parameter('use_sim_time').value:
        return None
    pub = node.create_publisher(topics.READY_TYPE, topics.READY, topics.READY_QOS)
    timer = None

    def check() -> None:
        if unmatched_endpoints(node, key, arms, extra):
            return
        timer.cancel()
        pub.publish(topics.READY_TYPE(data=node.get_name()))
        node.get_logger().info('ready: every lockstep endpoint matched its peers')
    timer = wall_timer(node, 0.05, check)
    return timer
