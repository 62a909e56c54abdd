"""The search strategies on their own (no runs): seeded, and for Optuna independent of the
order in which a round's results arrive, which is what makes a sweep's search independent of
the number of workers. The objective values are a fixed function of the configuration."""

import pytest

from coop_teleop_bringup.sweep.results import ConfigResult
from coop_teleop_bringup.sweep.spec import SweepSpec
from coop_teleop_bringup.sweep.strategies import make_strategy, point_overrides, points_of

SPEC = {'base': 'transport_base',
        'parameters': {'tanks.master.beta': {'low': 0.001, 'high': 0.1, 'log': True},
                       'tanks.master.desired_J': {'choices': [1.0, 2.0, 4.0]}},
        'objectives': [{'path': 'a', 'name': 'a'}, {'path': 'b', 'name': 'b', 'direction': 'maximize'}],
        'constraints': [{'path': 'c', 'le': 0.0}],
        'budget': 9, 'seed': 5}


def _result(config, params) -> ConfigResult:
    beta, level = params['tanks.master.beta'], params['tanks.master.desired_J']
    return ConfigResult(config, params, 'ok', objectives={'a': (beta - 0.01) ** 2 + level, 'b': beta * level},
                        violations=[beta - 0.05])


def _search(sampler: str, reverse: bool) -> list:
    strategy = make_strategy(SweepSpec.model_validate({**SPEC, 'strategy': {'name': 'optuna', 'sampler': sampler,
                                                                             'batch': 3}}))
    asked = []
    for configs in strategy.rounds():
        asked += configs
        results = [_result(i, p) for i, p in configs]
        strategy.tell(results[::-1] if reverse else results)
    return asked


@pytest.mark.parametrize('sampler', ['tpe', 'nsga2'])
def test_optuna_asks_the_same_configurations_whatever_order_a_round_ends_in(sampler):
    first = _search(sampler, reverse=False)
    assert [i for i, _ in first] == list(range(9))
    assert len({p['tanks.master.beta'] for _, p in first}) > 3        # it searches
    assert _search(sampler, reverse=True) == first


def test_random_is_seeded_and_a_point_sets_its_condition_keys_before_its_parameters():
    spec = SweepSpec.model_validate({**SPEC, 'strategy': {'name': 'random'},
                                     'conditions': {'delay': {'keys': ['x.y', 'x.z'], 'values': [0.2]}}})
    a, b = make_strategy(spec), make_strategy(spec)
    assert a.configs == b.configs and len(a.configs) == 9
    other = make_strategy(spec.model_copy(update={'seed': 6}))
    assert other.configs != a.configs
    point = points_of(spec, a.configs[:1])[0]
    beta = a.configs[0][1]['tanks.master.beta']
    assert point_overrides(spec, point)[:3] == ['x.y=0.2', 'x.z=0.2', f'tanks.master.beta={beta!r}']


def test_the_sweep_file_of_docs_sweeps_md_loads(tmp_path):
    from pathlib import Path
    from coop_teleop_bringup.sweep import load_sweep
    text = (Path(__file__).resolve().parents[2] / 'docs' / 'sweeps.md').read_text()
    block = text.split('```yaml\n', 1)[1].split('```', 1)[0]
    (tmp_path / 'doc.yaml').write_text(block)
    spec = load_sweep(tmp_path / 'doc.yaml')
    strategy = make_strategy(spec)
    assert strategy.total_configs == 36 and len(spec.condition_list()) == 8
    point = points_of(spec, strategy.configs[:1])[0]
    from coop_teleop_description.scenario import load_scenario
    load_scenario(spec.base, point_overrides(spec, point))     # a valid scenario
