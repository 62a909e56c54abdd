"""Shared pieces of the sweep tests: the sweep files, a results table read back, a run of
``coop-teleop sweep`` in this process, and the 1-worker table of the 2x2x2 grid.

The points are 0.2 s transports through the real floor engine (the same loop as
``coop-teleop run --engine floor``): the shortest run that still has every figure the sweep
reads, cheap enough that the grid runs several times in the test budget.
"""

import csv
from pathlib import Path

import pytest
import yaml

GRID = {
    'base': 'transport_base',
    'overrides': ['duration_s=0.2'],
    'parameters': {'tanks.master.beta': {'values': [0.01, 0.05]},
                   'controller.gains.K_v': {'values': [0.01, 0.02]}},
    'conditions': {'delay': {'keys': ['channel.master_to_slave.delay_s', 'channel.slave_to_master.delay_s'],
                             'values': [0.0, 0.05]}},
    'objectives': [{'path': 'metrics.object_velocity_error_rms.last_20s', 'name': 'velocity_error'},
                   {'path': 'passivity.min_tank_level_J.master', 'name': 'tank_low', 'direction': 'maximize',
                    'aggregate': 'worst'}],
    'constraints': [{'path': 'passivity.max_created_J', 'le': 1e-9},
                    {'path': 'metrics.contact_released', 'le': 0}],
}
N_POINTS = 8


def write_sweep(path: Path, **changes) -> Path:
    path.write_text(yaml.safe_dump({**GRID, **changes}, sort_keys=False))
    return path


def read_table(path: Path) -> list[dict]:
    with Path(path).open(newline='') as f:
        return list(csv.DictReader(f))


def without_wall_time(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != 'wall_time_s'} for r in rows]


def sweep_cli(capsys, *args) -> tuple[int, str, str]:
    """``coop-teleop sweep ARGS`` in this process: (exit code, stdout, stderr)."""
    from coop_teleop_bringup.cli import main
    capsys.readouterr()
    code = main(['sweep', *map(str, args), '--no-progress'])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope='session')
def grid_file(tmp_path_factory) -> Path:
    return write_sweep(tmp_path_factory.mktemp('sweep') / 'grid.yaml')


@pytest.fixture(scope='session')
def one_worker(grid_file, tmp_path_factory) -> Path:
    """The grid's results folder, run with one local worker (in a child process, as every sweep)."""
    from coop_teleop_bringup.cli import main
    out = tmp_path_factory.mktemp('one_worker') / 'out'
    assert main(['sweep', str(grid_file), '--out', str(out), '--workers', '1', '--no-progress']) == 0
    return out


def sweep_in_child(args, act, timeout: float = 120.0) -> tuple[int, str, str]:
    """``coop-teleop sweep ARGS`` as a child process in a session of its own (as a shell runs a
    command); ``act(proc)`` is called every 0.1 s until it returns True (it did what the test
    does to the sweep), then the sweep is awaited: (exit code, stdout, stderr). The child is
    killed whatever happens."""
    import os
    import signal
    import subprocess
    import sys
    import time
    proc = subprocess.Popen([sys.executable, '-m', 'coop_teleop_bringup.cli', 'sweep', *map(str, args),
                             '--no-progress'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        while not act(proc):
            assert proc.poll() is None, f'the sweep ended before the test acted: {proc.communicate()}'
            assert time.monotonic() < deadline, 'the test never got to act'
            time.sleep(0.1)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, stdout, stderr


def rows_in(path: Path) -> int:
    return len(read_table(path)) if path.exists() else 0
