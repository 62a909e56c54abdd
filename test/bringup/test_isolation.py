"""Runs are isolated by construction (coop_teleop_bringup.isolation).

* a graph in one process discovers nothing and is discovered by nobody, even by a
  participant on its very domain;
* a multi-process run takes a domain no other run of this user holds (lock file) and where
  no other participant talks (a look at the domain's DDS graph);
* runner-started graphs sign their energy packets with a key of their own;
* two runs at once, one of them with a process per node, do not cross: the one-process run
  equals its solo run bit for bit, the multi-process one records its own plant only.
"""

import json
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from coop_teleop_bringup import isolation, runner

import worker_resources

SETTINGS = ['duration_s=0.5']
# the outsiders list every participant on a domain: no other xdist worker's graph may talk meanwhile
pytestmark = pytest.mark.exclusive



def csv(folder, name):
    return np.loadtxt(folder / 'timeseries' / f'{name}.csv', delimiter=',', skiprows=1, ndmin=2)


def _outsider(domain: int) -> subprocess.Popen:
    """Another process on ``domain``: lists every node and topic it discovers until its stdin
    gets a line, then prints them as JSON (``communicate(input='\\n')``)."""
    code = textwrap.dedent(f'''
        import json, select, sys, time, rclpy
        from rclpy.context import Context
        ctx = Context(); rclpy.init(context=ctx, domain_id={domain})
        node = rclpy.create_node('outsider', context=ctx)
        nodes, topics = set(), set()
        print('up', flush=True)
        while not select.select([sys.stdin], [], [], 0.05)[0]:
            nodes |= {{n for n, _ in node.get_node_names_and_namespaces()}} - {{'outsider'}}
            topics |= {{t for t, _ in node.get_topic_names_and_types()}}
        print(json.dumps({{'nodes': sorted(nodes), 'topics': sorted(topics)}}))
        rclpy.try_shutdown(context=ctx)
    ''')
    proc = subprocess.Popen([sys.executable, '-c', code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == 'up'
    return proc


@pytest.fixture(scope='module')
def listened_run(tmp_path_factory):
    """(folder, summary, what an outsider on the run's domain saw) of one one-process run: what
    it heard is one test's subject, the run itself the reference of two runs at once."""
    out = tmp_path_factory.mktemp('solo')
    domain = runner.private_domain_id()
    # held by this process from conftest on, so no other test process's graph talks there; in the
    # rare case another one took it first, what the outsider hears would be that graph
    assert worker_resources.domain(domain) == domain, f'DDS domain {domain} is held by another test process'
    outsider = _outsider(domain)
    summary = runner.run('transport_base', out, SETTINGS, progress=False, plots=False, bag=False,
                         snapshots=False)
    seen = json.loads(outsider.communicate(input='\n', timeout=120)[0])
    return out, summary, seen, domain


def test_a_one_process_run_is_neither_heard_nor_hears(listened_run):
    _, summary, seen, domain = listened_run
    assert summary['domain_id'] == domain and summary['plant']['ticks'] == 500
    assert seen['nodes'] == [], seen                       # none of plant, relay, master, ...
    assert not any(t.startswith('/coop_teleop') or t == '/clock' for t in seen['topics']), seen
    # and the graph heard only itself: at most one live publisher per command stream
    assert max(n for _, _, n in summary['plant']['liveliness']) == 1


def test_a_claimed_domain_is_held_until_released():
    first = isolation.claim_domain()
    try:
        second = isolation.claim_domain(candidates=[first.domain_id] + list(isolation.DOMAIN_RANGE))
        assert second.domain_id != first.domain_id
        second.release()
        with pytest.raises(RuntimeError, match='no free DDS domain'):
            isolation.claim_domain(candidates=[first.domain_id])
    finally:
        first.release()
    again = isolation.claim_domain(candidates=[first.domain_id])
    assert again.domain_id == first.domain_id
    again.release()


def test_a_domain_where_someone_talks_is_skipped():
    with isolation.claim_domain() as quiet:
        busy = quiet.domain_id                     # nobody talks there (now): the outsider will
    outsider = _outsider(busy)
    try:
        t_end = time.monotonic() + 60.0            # until discovery has seen the outsider at all
        while isolation.domain_is_quiet(busy) and time.monotonic() < t_end:
            pass
        # a generous look: the subject is the skipping, not how fast a loaded machine discovers
        with isolation.claim_domain(candidates=[busy] + list(isolation.DOMAIN_RANGE), listen_s=10.0) as claim:
            assert claim.domain_id != busy
    finally:
        outsider.communicate(input='\n', timeout=60)


def test_runner_graphs_sign_energy_packets_with_a_key_of_their_own():
    from coop_teleop_description.scenario import load_scenario
    overrides, env = isolation.run_key_override(load_scenario('transport_base'))
    assert overrides == [f'security.hmac_key_env={isolation.RUN_KEY_ENV}'] and len(env[isolation.RUN_KEY_ENV]) == 64
    assert isolation.run_key_override(load_scenario('transport_base'))[1] != env          # fresh per run
    named = load_scenario('transport_base', ['security.hmac_key_env=MY_KEY'])
    assert isolation.run_key_override(named) == ([], {})                                 # the scenario's own key


def test_two_runs_at_once_do_not_cross(tmp_path, listened_run):
    """A run with a process per node (a subprocess, as a second user's would be) and a
    one-process run at the same time; the latter equals the same run alone."""
    solo_dir, solo, _, _ = listened_run
    other = subprocess.Popen([sys.executable, '-m', 'coop_teleop_bringup.cli', 'run', 'transport_base',
                              '--out', str(tmp_path / 'processes'), '--processes', '--no-progress', '--no-plots',
                              '--no-bag', '--no-snapshots'] + [a for s in SETTINGS for a in ('--set', s)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    both = runner.run('transport_base', tmp_path / 'both', SETTINGS, progress=False, plots=False, bag=False,
                      snapshots=False)
    _, err = other.communicate(timeout=600)
    assert other.returncode == 0, err
    for name in ('tank_master', 'tank_slave', 'arm_right_joints', 'arm_left_joints', 'object'):
        np.testing.assert_array_equal(csv(tmp_path / 'both', name), csv(solo_dir, name), err_msg=name)
    assert both['passivity'] == solo['passivity']
    assert max(n for _, _, n in both['plant']['liveliness']) == 1      # its own arm controllers only
    # the multi-process run recorded one graph: each tick's tank sample at most once, in order
    # (two graphs on its domain would interleave two series of the same stamps)
    t = csv(tmp_path / 'processes', 'tank_master')[:, 0]
    assert 0 < t.size <= 500 and np.all(np.diff(t) > 0)


def test_a_finished_graph_leaves_no_participant_on_its_domain(tmp_path, make_ros):
    """A test's own context and a graph run in this process, once closed, leave nothing a later
    participant on their domain could discover (a context's participant lives until its last node
    is destroyed, whether the context is shut down or not)."""
    import rclpy
    domain = worker_resources.domain(1 + (runner.private_domain_id() - 1 + 23) % 101)
    ros = make_ros(domain)
    ros.add(rclpy.create_node('left_over', context=ros.context))
    ros.close()
    runner.run('onedof_case2', tmp_path, ['duration_s=0.2'], progress=False, plots=False, bag=False,
               snapshots=False, domain_id=domain)
    assert isolation.domain_is_quiet(domain, listen_s=3.0)
