"""The plant's first tick waits until every node on the lockstep path has matched its peers.

Each lockstep node (relay, master, slave tank, arm controllers) publishes its name on
``lockstep/ready`` once every endpoint ``topics.lockstep_links`` lists for it has matched
(node_support.announce_ready_when_matched), and the plant starts only when the nodes of
``expected_ready`` (from the graph description) have all reported.

With one process per node, the master is started only after the plant has logged that its
ready gate is the one thing that still holds it (every other condition of its start is met:
the arm controller and the slave tank are there). The plant must then not step before the
master, and the relay, slave tank and arm controller that wait for the master's writers, have
reported ready (the order of the lines in the plant's own log), and the run must go through
without a missed or held tick, every node from tick 0. Nothing is timed: the timeouts only bound a failure.
The same reports in one process check that the links list no endpoint the two-arm transport
graph does not have (a node with an unmatched link never reports).
"""

from __future__ import annotations

import ast
import os
import signal
import sys
from pathlib import Path

from node_procs import SCENARIO, START_TIMEOUT_S, Graph, domain_id

from coop_teleop_bringup.graph import graph_specs
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs import topics

READY_BOUND_S = 300.0        # the plant's ready_timeout_s: a failure bound only, far above any start-up


def _exe(name: str) -> str:
    path = Path(sys.executable).with_name(name)
    assert path.exists(), f'console script {name} not installed next to {sys.executable}'
    return str(path)


def plant_stats(log: str) -> dict:
    line = next(line for line in log.splitlines() if 'plant stats: ' in line)
    return ast.literal_eval(line.split('plant stats: ', 1)[1])


def test_the_plant_waits_for_a_node_started_late_and_misses_no_tick(tmp_path):
    expected = graph_specs(load_scenario(SCENARIO), separate_processes=True)['plant'].parameters['expected_ready']
    assert sorted(expected) == ['arm_controller_slave', 'master', 'relay', 'slave_tank']
    plant_args = ['-p', 'expected_ready:=[' + ','.join(f'"{n}"' for n in expected) + ']',
                  '-p', 'start_delay_s:=0.0', '-p', f'ready_timeout_s:={READY_BOUND_S}']
    env = dict(os.environ, ROS_DOMAIN_ID=domain_id(40), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    overrides = ('duration_s=0.5',)
    first = {exe: _exe(exe) for exe in ('plant_node', 'relay_node', 'slave_tank_node', 'arm_controller_node')}
    with Graph(first, tmp_path, env, overrides, extra_args={'plant_node': plant_args}) as graph:
        graph.wait_for_log('plant_node', 'start waits for the ready report of: ')
        assert 'starting lockstep run' not in graph.log('plant_node')
        with Graph({'master_node': _exe('master_node')}, tmp_path, env, overrides) as late:
            graph.wait_for_log('plant_node', 'run finished', timeout_s=READY_BOUND_S + START_TIMEOUT_S,
                               others_alive=False)
            codes = {**graph.stop(signal.SIGINT), **late.stop(signal.SIGINT)}
    graph.assert_clean({exe: codes[exe] for exe in first})
    late.assert_clean({'master_node': codes['master_node']})
    plant = graph.log('plant_node').splitlines()
    start = next(i for i, line in enumerate(plant) if 'starting lockstep run' in line)
    for name in expected:
        reported = [i for i, line in enumerate(plant) if f'] [plant]: {name} ready (' in line]
        assert reported and reported[0] < start, f'{name}: no ready report before the start:\n' + '\n'.join(plant)
    stats = plant_stats(graph.log('plant_node'))
    assert stats['ticks'] == 500 and stats['not_ready'] == [], stats
    # (a repeated tick, after command_timeout_s of a slow sample, is a matter of load, not of the start)
    assert stats['missed_ticks'] == 0 and stats['held_ticks'] == 0, stats
    for log in [graph.log(exe) for exe in first] + [late.log('master_node')]:
        assert 'joined a running loop' not in log, log[-2000:]      # every node ran from tick 0


def test_every_node_of_the_transport_graph_reports_ready_in_one_process(ros):
    """The two-arm graph built by the in-process runner: every node the plant would expect reports
    (each of its links matched), and the plant's own sensor writers match their readers."""
    from coop_teleop_bringup.runner import create_graph
    from coop_teleop_runtime.node_support import unmatched_endpoints
    sc = load_scenario('transport_base', ['duration_s=0.1'])
    names = graph_specs(sc).ready_nodes
    assert len(names) == 3 + len(sc.arms)
    nodes = create_graph(sc.source, ['duration_s=0.1'], sc, ros.context)
    reported = set()
    probe = nodes['plant'].create_subscription(topics.READY_TYPE, topics.READY, lambda m: reported.add(m.data),
                                               topics.READY_QOS)
    for node in nodes.values():
        ros.executor.add_node(node)
    try:
        assert ros.spin_until(lambda: reported >= set(names), START_TIMEOUT_S), (reported, names)
        assert unmatched_endpoints(nodes['plant'], 'plant', nodes['plant'].world.arm_names,
                                   skip=(topics.CLOCK,)) == []
    finally:
        nodes['plant'].destroy_subscription(probe)
        for node in nodes.values():
            ros.executor.remove_node(node)
            node.destroy_node()
