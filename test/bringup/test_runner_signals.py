"""``coop-teleop run`` stopped by SIGINT or SIGTERM mid-run: exit code 0, no traceback, and the run
folder keeps what ran (summary.json with ``"interrupted": true``, a bag rosbags reads, the CSVs
and the figures), in one process, with a process per node and in the ROS-free loop
(``--engine floor``).

The runner is started as a subprocess in a session of its own (so the signal reaches it and
nothing else); the signal is sent once its progress bar shows the run under way, long
before the scenario's end.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

SCENARIO = 'transport_base'
DURATION_S = 30.0          # far longer than the test waits: the signal always comes mid-run
SIGNAL_AT_SIM_S = 0.1      # the signal comes once this much simulated time has run
START_TIMEOUT_S = 300.0    # generous: the machine may be loaded
EXIT_TIMEOUT_S = 120.0


def _wait_for_progress(log: Path, proc: subprocess.Popen, sim_s: float) -> None:
    """Until the runner's progress bar (stderr) shows ``sim_s`` of simulated time done."""
    t_end = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            pytest.fail(f'the runner exited ({proc.returncode}) before the run got going:\n{log.read_text()}')
        done = [float(x) for x in re.findall(rf'([0-9.]+)/{DURATION_S:.2f} s sim', log.read_text())]
        if done and max(done) >= sim_s:
            return
        time.sleep(0.2)
    pytest.fail(f'not {sim_s} s of simulated time within {START_TIMEOUT_S} s:\n{log.read_text()}')


def _run_and_signal(tmp_path: Path, sig: int, options: list[str]) -> tuple[int, str, Path]:
    out = tmp_path / 'run'
    log = tmp_path / 'runner.log'
    args = [sys.executable, '-m', 'coop_teleop_bringup.cli', 'run', SCENARIO, '--out', str(out),
            '--set', f'duration_s={DURATION_S:g}', '--no-snapshots'] + options
    with open(log, 'w') as stderr:
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    try:
        _wait_for_progress(log, proc, SIGNAL_AT_SIM_S)
        proc.send_signal(sig)
        code = proc.wait(timeout=EXIT_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return code, log.read_text(), out


def _check_run_folder(out: Path) -> dict:
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['interrupted'] is True
    assert 0.0 < summary['sim_time_s'] < DURATION_S
    assert summary['passivity']['max_created_J'] <= 1e-9
    assert np.isfinite(summary['metrics']['grasp_force_error_rms']['first_5s'])
    tank = np.loadtxt(out / 'timeseries' / 'tank_master.csv', delimiter=',', skiprows=1, ndmin=2)
    assert tank.shape[0] > 10 and tank[-1, 0] <= summary['sim_time_s'] + 1e-9
    for png in ('transport_errors.png', 'transport_adaptation.png', 'transport_energy.png'):
        assert (out / png).stat().st_size > 0, png
    from rosbags.highlevel import AnyReader
    with AnyReader([out / 'bag']) as reader:
        n_clock = sum(1 for c, _, _ in reader.messages() if c.topic == '/clock')
    assert n_clock == summary['messages_recorded']['/clock'] > 10
    return summary


# each signal once and each mode once: the runner handles SIGINT and SIGTERM alike (one handler),
# and every node executable's own SIGINT and SIGTERM exit is test_node_signals.py's
@pytest.mark.parametrize('sig, mode', [(signal.SIGINT, 'in_process'), (signal.SIGTERM, 'processes'),
                                       (signal.SIGTERM, 'floor')],
                         ids=['SIGINT-in_process', 'SIGTERM-processes', 'SIGTERM-floor'])
def test_a_stopped_run_exits_cleanly_and_keeps_what_ran(tmp_path, sig, mode):
    options = {'in_process': [], 'processes': ['--processes'], 'floor': ['--engine', 'floor']}[mode]
    code, stderr, out = _run_and_signal(tmp_path, sig, options)
    assert code == 0, stderr
    assert 'Traceback' not in stderr, stderr
    summary = _check_run_folder(out)
    assert summary['stopped_by'] == signal.Signals(sig).name
    if mode == 'floor':
        assert summary['engine'] == 'floor'
    else:
        assert summary['engine'] == 'graph' and summary['process_mode'] == mode
    if mode == 'processes':
        assert set(summary['process_exit_codes']) == {'plant', 'relay', 'master', 'slave_tank', 'arm_right', 'arm_left'}
