"""Test-wide set-up: each pytest process talks DDS on its own domain, on localhost only; and the
shared rclpy spin fixtures.

``ros`` (one test) and ``ros_module`` (one test module, for a graph run shared by several
tests) give a :class:`RosSpin`: its own rclpy Context on the runner's private DDS domain and an
EventsExecutor on it, shut down afterwards whatever the test did; ``make_ros(domain_id)`` makes
more, e.g. one per graph on a domain of its own. Tests wait with
``ros.spin_until(predicate, timeout)``, never for a fixed wall time: the timeout is a
generous bound for a slow or loaded machine, the predicate is what the test waits for.
"""

import os
import time
from contextlib import contextmanager

import pytest

os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


class RosSpin:
    """An rclpy Context on ``domain_id`` with an EventsExecutor, plus any extra contexts made by
    :meth:`new_context` (a node in a context of its own is a DDS participant of its own, as if it
    were another process)."""

    def __init__(self, domain_id: int) -> None:
        from rclpy.experimental.events_executor import EventsExecutor
        self.domain_id = domain_id
        self._contexts = []
        self.context = self.new_context()
        self.executor = EventsExecutor(context=self.context)

    def new_context(self):
        """A further initialised rclpy Context on the same domain, shut down by :meth:`close`."""
        import rclpy
        from rclpy.context import Context
        ctx = Context()
        rclpy.init(context=ctx, domain_id=self.domain_id)
        self._contexts.append(ctx)
        return ctx

    def add(self, *nodes):
        for node in nodes:
            self.executor.add_node(node)
        return nodes[0] if len(nodes) == 1 else nodes

    def spin_until(self, predicate, timeout: float, step: float = 0.05) -> bool:
        """Spin until ``predicate()`` is true (returns True) or ``timeout`` wall seconds have passed
        (returns the predicate's last value). ``step`` bounds one wait for work."""
        end = time.monotonic() + timeout
        while not predicate():
            left = end - time.monotonic()
            if left <= 0:
                return bool(predicate())
            self.executor.spin_once(timeout_sec=min(step, left))
        return True

    def spin_for(self, seconds: float, step: float = 0.05) -> None:
        """Spin for ``seconds`` of wall time (to let work that is not awaited run, e.g. pacing a
        publisher; never to wait for a result)."""
        self.spin_until(lambda: False, seconds, step)

    def close(self) -> None:
        """Shut every context down, as runner.run does; not EventsExecutor.shutdown(), which can
        hang the test process in a futex wait in a module's teardown."""
        import rclpy
        for ctx in self._contexts:
            rclpy.try_shutdown(context=ctx)


@contextmanager
def _spins():
    """``make(domain_id=None)`` -> a new :class:`RosSpin` (default domain: the runner's private
    domain of this process); every one made is closed at the end."""
    from coop_teleop_bringup.runner import private_domain_id
    made = []

    def make(domain_id: int | None = None) -> RosSpin:
        made.append(RosSpin(private_domain_id() if domain_id is None else domain_id))
        return made[-1]
    try:
        yield make
    finally:
        for spin in reversed(made):
            spin.close()


@pytest.fixture
def make_ros():
    """A factory of :class:`RosSpin` (e.g. one per graph on a domain of its own), closed after the test."""
    with _spins() as make:
        yield make


@pytest.fixture
def ros(make_ros):
    return make_ros()


@pytest.fixture(scope='module')
def ros_module():
    with _spins() as make:
        yield make()


@pytest.fixture(scope='session')
def transport_base_run(tmp_path_factory):
    """(folder, summary) of one 1 s run of transport_base (``summary['scenario_overrides']``), through the node
    graph in one process with its plots, bag and snapshots: the tests that check different things
    of this same run (equal to the ROS-free loop, the bag and the figures, the reference for the
    runs with a named relay) share it. Its DDS domain is apart from this process's default one,
    where other graphs of the suite run."""
    from coop_teleop_bringup.runner import private_domain_id, run
    out = tmp_path_factory.mktemp('transport_base_run')
    summary = run('transport_base', out, ['duration_s=1.0'], progress=False,
                  domain_id=1 + (private_domain_id() - 1 + 50) % 101)
    return out, summary
