"""Ctrl-C stops a sweep cleanly (exit 0, a line saying how many points remain, every ended
point kept) and the same command resumes it, running only the points without a row; a local
worker process killed while it runs a point breaks the pool, and the points that were in it
run again in a new one."""

import os
import re
import signal

from conftest import N_POINTS, read_table, rows_in, sweep_cli, sweep_in_child, without_wall_time, write_sweep


def test_an_interrupted_sweep_resumes_and_recomputes_nothing_finished(grid_file, one_worker, tmp_path, capsys):
    out = tmp_path / 'out'

    def interrupt_after_two_points(sweep) -> bool:
        if rows_in(out / 'results.csv') < 2:
            return False
        os.killpg(sweep.pid, signal.SIGINT)       # to its process group, as Ctrl-C in a shell
        return True
    code, stdout, stderr = sweep_in_child([grid_file, '--out', out, '--workers', 1], interrupt_after_two_points)
    assert code == 0, stderr
    kept = read_table(out / 'results.csv')
    assert 2 <= len(kept) < N_POINTS and all(r['status'] == 'ok' for r in kept)
    assert re.search(rf'stopped by SIGINT: {len(kept)} point\(s\) run, .*; {N_POINTS - len(kept)} point\(s\) remain',
                     stdout), stdout
    assert not (out / 'configs.csv').exists()

    code, stdout, err = sweep_cli(capsys, grid_file, '--out', out, '--workers', 2)
    assert code == 0, err
    assert f'{N_POINTS - len(kept)} point(s) run, {len(kept)} finished one(s) skipped' in stdout
    rows = read_table(out / 'results.csv')
    by_key = {r['key']: r for r in rows}
    assert all(by_key[r['key']] == r for r in kept)          # wall times too: not run again
    assert without_wall_time(rows) == without_wall_time(read_table(one_worker / 'results.csv'))

    # the folder's points ran with duration_s=0.2: the same folder with another is refused
    other = write_sweep(tmp_path / 'longer.yaml', overrides=['duration_s=0.3'])
    code, stdout, err = sweep_cli(capsys, other, '--out', out)
    assert code == 2 and 'ran with another overrides' in err, err


def test_a_local_worker_killed_mid_point_has_its_points_run_again(one_worker, tmp_path):
    import psutil
    # half the grid (K_v at 0.01): the same parameters and conditions, so the same keys and figures
    half = write_sweep(tmp_path / 'half.yaml', parameters={'tanks.master.beta': {'values': [0.01, 0.05]},
                                                           'controller.gains.K_v': {'values': [0.01]}})
    out = tmp_path / 'out'

    def kill_a_worker_inside_a_point(sweep) -> bool:
        # once a point has ended, both workers are inside one of the three left
        workers = [c for c in psutil.Process(sweep.pid).children() if 'spawn_main' in ' '.join(c.cmdline())]
        if rows_in(out / 'results.csv') < 1 or not workers:
            return False
        workers[0].kill()
        return True
    code, stdout, stderr = sweep_in_child([half, '--out', out, '--workers', 2], kill_a_worker_inside_a_point)
    assert code == 0, stderr
    assert 'a worker process died; ' in stderr
    rows = read_table(out / 'results.csv')
    full = {r['key']: r for r in read_table(one_worker / 'results.csv')}
    assert len(rows) == 4 and len({r['key'] for r in rows}) == 4
    drop = ('wall_time_s', 'config', 'condition')
    assert all({k: v for k, v in r.items() if k not in drop} == {k: v for k, v in full[r['key']].items()
                                                                  if k not in drop} for r in rows)
