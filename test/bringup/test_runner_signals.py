"""``coop-teleop run`` stopped by SIGINT or SIGTERM mid-run: exit code 0, no traceback, and the run
folder keeps what ran (summary.json with ``"interrupted": true``, a bag rosbags reads, the CSVs
and the figures), in one process, with a process per node and in the ROS-free loop
(``--engine floor``). Killed (SIGKILL), a run leaves the MCAP file its bag was being written to:
the MCAP reader reads it up to its last written chunk, and ``coop-teleop bag-reindex`` makes it
a bag rosbags reads.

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


def _wait_for_progress(log: Path, proc: subprocess.Popen, sim_s: float) -> float:
    """Until the runner's progress bar (stderr) shows ``sim_s`` of simulated time done; what it shows."""
    t_end = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            pytest.fail(f'the runner exited ({proc.returncode}) before the run got going:\n{log.read_text()}')
        done = [float(x) for x in re.findall(rf'([0-9.]+)/{DURATION_S:.2f} s sim', log.read_text())]
        if done and max(done) >= sim_s:
            return max(done)
        time.sleep(0.2)
    pytest.fail(f'not {sim_s} s of simulated time within {START_TIMEOUT_S} s:\n{log.read_text()}')


def _run_and_signal(tmp_path: Path, sig: int, options: list[str], at_sim_s: float = SIGNAL_AT_SIM_S
                    ) -> tuple[int, str, Path, float]:
    """(exit code, stderr, run folder, simulated time the progress bar showed at the signal)."""
    out = tmp_path / 'run'
    log = tmp_path / 'runner.log'
    args = [sys.executable, '-m', 'coop_teleop_bringup.cli', 'run', SCENARIO, '--out', str(out),
            '--set', f'duration_s={DURATION_S:g}', '--no-snapshots'] + options
    with open(log, 'w') as stderr:
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    try:
        shown = _wait_for_progress(log, proc, at_sim_s)
        proc.send_signal(sig)
        code = proc.wait(timeout=EXIT_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return code, log.read_text(), out, shown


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
    code, stderr, out, _ = _run_and_signal(tmp_path, sig, options)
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


KILL_AT_SIM_S = 1.0
# what the open chunk of a killed writer (recorder.BagStream, lost) can hold: less than CHUNK_BYTES
# (1 MiB), and transport_base records about 4 MB of messages per simulated second, so at most
# 0.25 s of them; the messages before it are in chunks already in the file
LOST_AT_MOST_S = 0.5


def test_a_killed_run_leaves_an_mcap_file_read_up_to_its_last_chunk(tmp_path):
    """SIGKILL once ``KILL_AT_SIM_S`` of a floor run (the engine whose recording is synchronous with
    its ticks: all of a tick's messages are recorded when the bar shows it) is shown: no
    metadata.yaml, an MCAP file the MCAP reader reads with every topic up to at least the shown
    time less ``LOST_AT_MOST_S``; ``coop-teleop bag-reindex`` makes the folder a rosbag2 bag
    rosbags reads with the same messages."""
    from rosbags.highlevel import AnyReader

    from coop_teleop_bringup.bagio import mcap_records
    from coop_teleop_bringup.cli import main
    code, stderr, out, shown = _run_and_signal(tmp_path, signal.SIGKILL, ['--engine', 'floor'], KILL_AT_SIM_S)
    assert code == -signal.SIGKILL, stderr
    bag = out / 'bag'
    assert not (bag / 'metadata.yaml').exists() and not (out / 'summary.json').exists()
    (mcap,) = bag.glob('*.mcap')
    rows = list(mcap_records(mcap))
    clock = [t for topic, _, t, _ in rows if topic == '/clock']
    assert clock == sorted(clock) and clock[0] == 0
    assert clock[-1] >= (shown - LOST_AT_MOST_S) * 1e9, (clock[-1], shown)
    assert len({topic for topic, _, _, _ in rows}) >= 20        # the tick's topics, not only /clock

    assert main(['bag-reindex', str(bag)]) == 0
    assert (bag / 'metadata.yaml').exists()
    with AnyReader([bag]) as reader:
        again = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    assert sorted(again) == sorted((topic, t, bytes(raw)) for topic, _, t, raw in rows)
    assert main(['bag-reindex', str(bag)]) == 2                 # closed now: nothing to do


def test_a_killed_writer_keeps_what_it_flushed(tmp_path):
    """recorder.BagStream in a process killed after writing: every message written before the
    last write-out (with ``FLUSH_S`` 0 every write is one) is in its MCAP file."""
    script = f"""
import sys, time
from coop_teleop_bringup.recorder import BagStream
BagStream.FLUSH_S = 0.0
bag = BagStream({str(tmp_path / 'bag')!r}, {{'/clock': 'rosgraph_msgs/msg/Clock'}})
for k in range(500):
    bag.write('/clock', k, bytes([0, 1, 0, 0]) + k.to_bytes(4, 'little') + bytes(4))
print('written', flush=True)
time.sleep(600)
"""
    proc = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == 'written'
    finally:
        proc.kill()
        proc.wait()
    from coop_teleop_bringup.bagio import mcap_records
    (mcap,) = (tmp_path / 'bag').glob('*.mcap')
    assert [t for _, _, t, _ in mcap_records(mcap)] == list(range(500))
