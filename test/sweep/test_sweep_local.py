"""``coop-teleop sweep`` with the local process pool: the table does not depend on the number
of workers, a bad value is a failed row, the best configuration runs, a bad sweep file is
one line and exit 2."""

import json

from conftest import N_POINTS, read_table, sweep_cli, without_wall_time, write_sweep


def test_the_grid_has_every_point_once_and_every_figure(one_worker):
    rows = read_table(one_worker / 'results.csv')
    assert len(rows) == N_POINTS and len({r['key'] for r in rows}) == N_POINTS
    assert [(int(r['config']), int(r['condition'])) for r in rows] == [(i, j) for i in range(4) for j in range(2)]
    assert all(r['status'] == 'ok' and r['error'] == '' for r in rows)
    assert all(float(r['metrics.object_velocity_error_rms.last_20s']) > 0 for r in rows)
    # the values follow the parameters: a larger transfer constant beta empties the master tank faster
    low = {(r['tanks.master.beta'], r['controller.gains.K_v'], r['delay']): float(r['passivity.min_tank_level_J.master'])
           for r in rows}
    assert low[('0.05', '0.01', '0.05')] < low[('0.01', '0.01', '0.05')]
    for name in ('configs.csv', 'pareto.csv', 'pareto.png', 'objectives_vs_parameters.png', 'heatmap_0.png',
                 'heatmap_1.png', 'best_velocity_error.yaml', 'best_tank_low.yaml', 'best_equal.yaml'):
        assert (one_worker / name).stat().st_size > 0, name
    front = read_table(one_worker / 'pareto.csv')
    assert front and all(r['feasible'] == 'True' for r in front)


def test_two_local_workers_give_the_same_table(one_worker, grid_file, tmp_path, capsys):
    code, out, err = sweep_cli(capsys, grid_file, '--out', tmp_path / 'two', '--workers', 2)
    assert code == 0, err
    assert f'{N_POINTS} point(s) run' in out
    assert without_wall_time(read_table(tmp_path / 'two' / 'results.csv')) == \
        without_wall_time(read_table(one_worker / 'results.csv'))
    assert (tmp_path / 'two' / 'configs.csv').read_text() == (one_worker / 'configs.csv').read_text()


def test_the_best_configuration_runs_with_coop_teleop_run(one_worker, tmp_path, capsys):
    from coop_teleop_bringup.cli import main
    best = one_worker / 'best_equal.yaml'
    config = int(best.read_text().split('configuration ')[1].split()[0])
    assert main(['run', str(best), '--engine', 'floor', '--out', str(tmp_path / 'run'), '--no-progress',
                 '--no-bag', '--no-plots', '--no-snapshots']) == 0
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    # the base's delay is the sweep's condition 1 (0.05 s): the same run, the same figures
    row = next(r for r in read_table(one_worker / 'results.csv') if int(r['config']) == config
               and r['condition'] == '1')
    assert repr(summary['metrics']['object_velocity_error_rms']['last_20s']) == \
        row['metrics.object_velocity_error_rms.last_20s']
    assert repr(summary['passivity']['min_tank_level_J']['master']) == row['passivity.min_tank_level_J.master']


def test_an_invalid_value_is_one_failed_row_and_the_sweep_goes_on(tmp_path, capsys):
    sweep = write_sweep(tmp_path / 'bad_value.yaml', parameters={'tanks.master.desired_J': {'values': [-1.0, 2.0]}},
                        conditions={})
    code, out, err = sweep_cli(capsys, sweep, '--out', tmp_path / 'out')
    assert code == 0, err
    rows = read_table(tmp_path / 'out' / 'results.csv')
    assert [r['status'] for r in rows] == ['invalid', 'ok']
    assert rows[0]['error'].startswith('tanks.master.desired_J: ') and 'greater than 0' in rows[0]['error']
    assert '2 point(s) run' in out and '1 failed' in out
    assert 'tanks:\n  master:\n    desired_J: 2.0' in (tmp_path / 'out' / 'best_velocity_error.yaml').read_text()


def test_a_bad_sweep_file_is_one_line_naming_the_key_and_exit_2(tmp_path, capsys):
    cases = {'strategy': ({'strategy': {'name': 'annealing'}}, 'strategy.name: '),
             'range': ({'parameters': {'tanks.master.beta': {'low': 0.1, 'high': 0.01, 'steps': 3}}},
                       "parameters['tanks.master.beta']"),
             'budget': ({'strategy': {'name': 'random'}}, 'budget: missing'),
             'weighting': ({'weightings': [{'name': 'w', 'weights': {'nope': 1.0}}]}, "no objective(s) ['nope']"),
             'base': ({'base': 'no_such_scenario'}, 'base: ')}
    for name, (change, expected) in cases.items():
        code, out, err = sweep_cli(capsys, write_sweep(tmp_path / f'{name}.yaml', **change), '--out', tmp_path / name)
        assert code == 2, (name, err)
        assert err.count('\n') == 1 and err.startswith('coop-teleop: ') and expected in err, (name, err)
        assert not (tmp_path / name).exists(), name
