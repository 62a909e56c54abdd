"""Test-wide set-up: each pytest process talks DDS on domains of its own, on localhost only; the
shared rclpy spin fixtures; and the machine's share of a test among pytest-xdist workers.

Every DDS domain a test picks comes from :func:`worker_resources.domain`, every TCP port block
from :func:`worker_resources.port_block`: held through lock files by the process that picked it,
so that xdist workers (``./dev.sh test`` runs the suite on two), separate pytest runs and
multi-process coop-teleop runs of this user never share one. Under xdist a test marked
``exclusive`` (CPU burners, timing-sensitive tests, probes of who else is on a domain) runs while
no other worker is inside a test; without xdist the mark does nothing.

``ros`` (one test) and ``ros_module`` (one test module, for a graph run shared by several
tests) give a :class:`RosSpin`: its own rclpy Context on this process's domain (the one held for
the runner's private domain id) and an EventsExecutor on it, shut down afterwards whatever the
test did; ``make_ros(domain_id)`` makes more, e.g. one per graph on a domain of its own. Tests wait with
``ros.spin_until(predicate, timeout)``, never for a fixed wall time: the timeout is a
generous bound for a slow or loaded machine, the predicate is what the test waits for.
"""

import os
from contextlib import contextmanager
from pathlib import Path

import pytest

import worker_resources
from coop_teleop_bringup.runner import private_domain_id
from ros_spin import RosSpin

# The runner's private domain of this process (its one-process graphs' domain) is held first, so no
# other test process picks it for a graph or a listener of its own: test_isolation listens there.
PRIVATE_DOMAIN_HELD = worker_resources.domain(private_domain_id())

# The domain of the processes a test starts with this environment: the user's ROS_DOMAIN_ID, else
# one of this process's (an xdist worker replaces the one its controller picked for itself).
_PICKED_BY = os.environ.get('COOP_TELEOP_TEST_DOMAIN_OF')
if 'ROS_DOMAIN_ID' not in os.environ or (_PICKED_BY is not None and _PICKED_BY != str(os.getpid())):
    os.environ['ROS_DOMAIN_ID'] = str(worker_resources.domain(1 + (os.getpid() + 30) % 101))
    os.environ['COOP_TELEOP_TEST_DOMAIN_OF'] = str(os.getpid())
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def pytest_configure(config):
    config.addinivalue_line('markers', 'exclusive: under pytest-xdist, runs while no other worker is inside a '
                                       'test (CPU burners, timing-sensitive tests, probes of a domain\'s participants)')


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Under xdist, each test (its fixtures' set-up and teardown included) holds a share of the
    machine: exclusive for a test marked so, shared otherwise (worker_resources.machine_share)."""
    if worker_resources.xdist_workers() == 1:
        return (yield)
    # an xdist worker's basetemp is a folder of the controller's, one per test run
    run_folder = Path(item.config.option.basetemp).parent
    with worker_resources.machine_share(run_folder, item.get_closest_marker('exclusive') is not None):
        return (yield)


@contextmanager
def _spins():
    """``make(domain_id=None)`` -> a new :class:`RosSpin` (default domain: this process's domain
    held for the runner's private domain id); every one made is closed at the end."""
    made = []

    def make(domain_id: int | None = None) -> RosSpin:
        if domain_id is not None and not worker_resources.holds_domain(domain_id):
            # a domain not held may be another test process's, whose graph would talk to this one
            raise ValueError(f'make_ros({domain_id}): pick the domain with worker_resources.domain()')
        made.append(RosSpin(worker_resources.domain(private_domain_id()) if domain_id is None else domain_id))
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
    from coop_teleop_bringup.runner import run
    out = tmp_path_factory.mktemp('transport_base_run')
    summary = run('transport_base', out, ['duration_s=1.0'], progress=False,
                  domain_id=worker_resources.domain(1 + (private_domain_id() - 1 + 50) % 101))
    return out, summary


@pytest.fixture(scope='session')
def onedof_case4_run(tmp_path_factory):
    """(folder, summary) of one 1 s run of onedof_case4 through the node graph in one process, with
    its figure and bag: the energy balance of the four 1-DOF cases (test_onedof_graph.py) and the
    figure redrawn from the bag (test_plots_bag.py, on a copy) are checked on it."""
    from coop_teleop_bringup.runner import run
    out = tmp_path_factory.mktemp('onedof_case4_run')
    summary = run('onedof_case4', out, ['duration_s=1'], progress=False,
                  domain_id=worker_resources.domain(1 + (private_domain_id() - 1 + 60) % 101))
    return out, summary
