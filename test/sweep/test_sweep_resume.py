"""Ctrl-C stops a sweep cleanly (exit 0, a line saying how many points remain, every ended
point kept) and the same command resumes it, running only the points without a row."""

import os
import re
import signal
import subprocess
import sys
import time

from conftest import N_POINTS, read_table, sweep_cli, without_wall_time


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
