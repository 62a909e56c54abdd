"""The one description of the node graph (coop_teleop_bringup.graph): nodes, roles, counts, guards."""

import pytest

from coop_teleop_bringup.graph import graph_specs
from coop_teleop_description.scenario import load_scenario
from coop_teleop_msgs.security import guarded_topics


@pytest.mark.parametrize('name, arms', [('transport_base', ['right', 'left']), ('onedof_case4', ['slave']),
                                        ('transport_3arms', None)])
def test_one_node_per_role_and_one_arm_controller_per_arm(name, arms):
    sc = load_scenario(name)
    arms = arms or [a.name for a in sc.arms]
    g = graph_specs(sc)
    assert g.keys() == ['plant', 'relay', 'master', 'slave_tank'] + [f'arm_{a}' for a in arms]
    assert [s.name for s in g][4:] == [f'arm_controller_{a}' for a in arms]
    assert [s.parameters['arm'] for s in g.nodes[4:]] == arms
    assert len({s.name for s in g}) == len(g.nodes)
    assert [s.role for s in g][:2] == ['clock', 'relay'] and all(s.role == 'sim_time' for s in g.nodes[2:])


def test_clock_subscribers_count_every_time_source_once():
    sc = load_scenario('transport_3arms')
    n = len(sc.arms)
    # relay, master, slave tank, n arms: one time source each, + the relay's own /clock subscription
    assert graph_specs(sc, separate_processes=True).clock_subscribers == 3 + n + 1
    # + the recorder's own subscription and its time source
    with_rec = graph_specs(sc, separate_processes=True, recorder=True)
    assert with_rec.clock_subscribers == 3 + n + 1 + 2
    assert with_rec['plant'].parameters['expected_clock_subscribers'] == with_rec.clock_subscribers
    assert with_rec['plant'].parameters['extra_sensor_subscribers'] == 1
    # the start gate: every node between /clock and the plant's command input reports ready
    ready = with_rec['plant'].parameters['expected_ready']
    assert ready == with_rec.ready_nodes == [s.name for s in with_rec.nodes[1:]]
    assert all(s.parameters['extra_readers'] == 1 for s in with_rec.nodes[1:])
    assert not any('extra_readers' in s.parameters for s in graph_specs(sc, separate_processes=True).nodes[1:])
    # one process: the plant does not wait (every node exists before the executor spins)
    assert not {'expected_clock_subscribers', 'expected_ready'} & set(graph_specs(sc)['plant'].parameters)


def test_parameters_are_the_same_for_every_way_of_starting_a_node():
    sc = load_scenario('transport_base')
    g = graph_specs(sc, separate_processes=True)
    arm = g['arm_right']
    params = arm.all_parameters('transport_base', ['seed=3', 'tanks.enabled=false'])
    assert params == {'scenario_file': 'transport_base', 'scenario_overrides': ['seed=3', 'tanks.enabled=false'],
                      'use_sim_time': True, 'arm': 'right'}
    assert arm.launch_parameters('transport_base', ['seed=3', 'tanks.enabled=false']) == [params]
    cmd = arm.command('/bin/arm_controller_node', 'transport_base', ['seed=3', 'tanks.enabled=false'])
    assert cmd == ['/bin/arm_controller_node', '--ros-args', '-r', '__node:=arm_controller_right',
                   '-p', 'scenario_file:=transport_base', '-p', 'scenario_overrides:=["seed=3","tanks.enabled=false"]',
                   '-p', 'use_sim_time:=true', '-p', 'arm:=right']
    plant = g['plant'].all_parameters('transport_base', [])
    assert 'use_sim_time' not in plant and 'scenario_overrides' not in plant


def test_hardware_graph_has_the_bridge_and_no_sim_time():
    sc = load_scenario('transport_rr_planar')
    g = graph_specs(sc, hardware=True)
    assert g.keys()[0] == 'bridge' and 'plant' not in g.keys()
    assert not any(s.sim_time for s in g)
    assert g['relay'].parameters['poll_period_s'] > 0 and g['master'].parameters['real_time'] is True
    with pytest.raises(KeyError, match='plant'):
        g['plant']


def test_the_guarded_topics_are_each_guarded_by_a_node():
    """Between them, the simulated and the hardware graph guard every topic security.py accepts."""
    sc = load_scenario('transport_base')
    arms = ['right', 'left']
    sim, hw = graph_specs(sc), graph_specs(sc, hardware=True)
    assert sim.guarded_topics | hw.guarded_topics == guarded_topics(arms)
    owners = {}
    for spec in sim:
        for t in spec.guards:
            owners.setdefault(t, []).append(spec.key)
    assert all(len(v) == 1 or all(k.startswith('arm_') for k in v) for v in owners.values()), owners


def test_in_process_build_names_and_configures_the_nodes(ros):
    """NodeSpec.build: the node's name and parameters as the process command gives them."""
    sc = load_scenario('transport_base')
    spec = graph_specs(sc)['arm_left']
    node = spec.build(ros.context, 'transport_base', ['seed=3'])
    assert node.get_name() == 'arm_controller_left' and node.arm == 'left'
    assert node.get_parameter('use_sim_time').value is True
    assert list(node.get_parameter('scenario_overrides').value) == ['seed=3']
    node.destroy_node()
