"""A run validates its scenario once: ``load_scenario`` checks every key, and nothing the run builds
from the typed scenario (world, controllers, tanks, links, master, recording, summary) checks it
again. A graph's nodes are given the scenario as parameters (file and overrides), and each of them
validates what it is given once, at start-up."""

import pytest

from coop_teleop_description import scenario_model
from coop_teleop_description.scenario import load_scenario, resolve_scenario_path

OVERRIDES = ['duration_s=0.5']
QUIET = dict(progress=False, plots=False, bag=False, snapshots=False)


@pytest.fixture
def validations(monkeypatch):
    """The source of every ``validate_scenario`` call made while the test runs."""
    calls = []
    real = scenario_model.validate_scenario

    def counted(data, source=''):
        calls.append(source or str(data.get('_source', '')))
        return real(data, source)
    monkeypatch.setattr(scenario_model, 'validate_scenario', counted)
    return calls


def test_run_floor_of_a_loaded_scenario_validates_it_once(validations):
    from coop_teleop_bringup.floor import run_floor
    out = run_floor(load_scenario('transport_base', OVERRIDES))
    assert out['ticks'] == 500
    assert validations == [str(resolve_scenario_path('transport_base'))]


def test_a_floor_engine_run_validates_once(validations, tmp_path):
    from coop_teleop_bringup.runner import run
    summary = run('transport_base', tmp_path, OVERRIDES, engine='floor', **QUIET)
    assert summary['engine'] == 'floor' and not summary['interrupted']
    assert validations == [summary['scenario_file']]


def test_a_graph_run_validates_once_in_the_runner_and_once_in_each_node(validations, tmp_path):
    from coop_teleop_bringup.graph import graph_specs
    from coop_teleop_bringup.runner import run
    summary = run('transport_base', tmp_path, OVERRIDES, **QUIET)
    assert summary['engine'] == 'graph' and not summary['interrupted']
    seen = list(validations)
    nodes = len(graph_specs(load_scenario('transport_base')).nodes)
    assert nodes == 6                                 # plant, relay, master, slave tank, two arm controllers
    assert seen == [summary['scenario_file']] * (1 + nodes)
