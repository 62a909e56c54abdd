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
from contextlib import contextmanager

import pytest

from ros_spin import RosSpin

os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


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


@pytest.fixture(scope='session')
def onedof_case4_run(tmp_path_factory):
    """(folder, summary) of one 1 s run of onedof_case4 through the node graph in one process, with
    its figure and bag: the energy balance of the four 1-DOF cases (test_onedof_graph.py) and the
    figure redrawn from the bag (test_plots_bag.py, on a copy) are checked on it."""
    from coop_teleop_bringup.runner import private_domain_id, run
    out = tmp_path_factory.mktemp('onedof_case4_run')
    summary = run('onedof_case4', out, ['duration_s=1'], progress=False,
                  domain_id=1 + (private_domain_id() - 1 + 60) % 101)
    return out, summary
