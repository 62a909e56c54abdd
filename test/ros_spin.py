"""An rclpy Context with an EventsExecutor for tests and test tools (the ``ros`` fixtures of
conftest.py, and scripts such as bridge/rr_graph.py that run a graph on their own)."""

import time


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
        """Destroy the executor's nodes and shut every context down, as runner.run does (so no
        participant of the test outlives it on its domain); not EventsExecutor.shutdown(), which
        can hang the test process in a futex wait in a module's teardown."""
        from coop_teleop_runtime.node_support import shut_down
        nodes = self.executor.get_nodes()
        for ctx in self._contexts:
            shut_down(ctx, [n for n in nodes if n.context is ctx])
