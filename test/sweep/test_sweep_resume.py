"""Ctrl-C stops a sweep cleanly (exit 0, a line saying how many points remain, every ended
point kept) and the same command resumes it, running only the points without a row; a local
worker process killed while it runs a point breaks the pool, and the points that were in it
run again in a new one."""

import os
import re
import signal
import subprocess
import sys
import time

from conftest import N_POINTS, read_table, sweep_cli, without_wall_time, write_sweep


def test_an_interrupted_sweep_resumes_and_recomputes_nothing_finished(grid_file, one_worker, tmp_path, capsys):
    out = tmp_path / 'out'
    # its own session, as a shell runs a command; the signal goes to that process group, as Ctrl-C does
    sweep = subprocess.Popen([sys.executable, '-m', 'coop_teleop_bringup.cli', 'sweep', str(grid_file), '--out',
                              str(out), '--workers', '1', '--no-progress'],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while sweep.poll() is None and time.monotonic() < deadline and (
                not (out / 'results.csv').exists() or len(read_table(out / 'results.csv')) < 2):
            time.sleep(0.1)
        assert sweep.poll() is None, 'the sweep ended before it could be interrupted'
        os.killpg(sweep.pid, signal.SIGINT)
        stdout, stderr = sweep.communicate(timeout=60)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.wait()
    assert sweep.returncode == 0, stderr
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
    sweep = subprocess.Popen([sys.executable, '-m', 'coop_teleop_bringup.cli', 'sweep', str(half), '--out',
                              str(out), '--workers', '2', '--no-progress'],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline, killed = time.monotonic() + 120, None
        while killed is None and sweep.poll() is None and time.monotonic() < deadline:
            # once a point has ended, both workers are inside one of the three left
            ended = (out / 'results.csv').exists() and len(read_table(out / 'results.csv')) >= 1
            workers = [c for c in psutil.Process(sweep.pid).children() if 'spawn_main' in ' '.join(c.cmdline())]
            if ended and workers:
                killed = workers[0].pid
                workers[0].kill()
            time.sleep(0.1)
        assert killed is not None, 'no worker ever ran a point'
        stdout, stderr = sweep.communicate(timeout=300)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
    assert sweep.returncode == 0, stderr
    assert 'a worker process died; ' in stderr
    rows = read_table(out / 'results.csv')
    full = {r['key']: r for r in read_table(one_worker / 'results.csv')}
    assert len(rows) == 4 and len({r['key'] for r in rows}) == 4
    drop = ('wall_time_s', 'config', 'condition')
    assert all({k: v for k, v in r.items() if k not in drop} == {k: v for k, v in full[r['key']].items()
                                                                  if k not in drop} for r in rows)
