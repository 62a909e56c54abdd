"""The sweep on a real Dask cluster on loopback: a scheduler and two worker processes started
here, as a user starts them (``dask scheduler`` / ``dask worker``), torn down whatever the
tests do. The same grid gives the local pool's table; a worker killed while it runs a point
still leaves every point in the table once, with the same figures."""

import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import N_POINTS, read_table, sweep_cli, without_wall_time


@pytest.fixture(scope='module')
def cluster():
    """(scheduler address, {worker name: process}) of a scheduler and two one-thread workers."""
    from coop_teleop_bringup.sweep.cluster import loopback_cluster
    with loopback_cluster(2) as running:
        yield running


def test_a_dask_cluster_gives_the_local_table(cluster, grid_file, one_worker, tmp_path, capsys):
    address, _ = cluster
    code, out, err = sweep_cli(capsys, grid_file, '--out', tmp_path / 'dask', '--scheduler', address)
    assert code == 0, err
    assert f'{N_POINTS} point(s) run' in out
    assert without_wall_time(read_table(tmp_path / 'dask' / 'results.csv')) == \
        without_wall_time(read_table(one_worker / 'results.csv'))


def _busy_worker(address: str) -> str | None:
    """The name of a worker that has a sweep point, or None."""
    from distributed import Client
    with Client(address, timeout='10s') as client:
        info = client.scheduler_info(n_workers=-1)['workers']
        for worker, keys in client.processing().items():
            if any(str(k).startswith('coop-teleop-point-') for k in keys):
                return info[worker]['name']
    return None


def test_a_worker_killed_mid_sweep_leaves_every_point_once(cluster, grid_file, one_worker, tmp_path):
    address, workers = cluster
    out = tmp_path / 'killed'
    sweep = subprocess.Popen([sys.executable, '-m', 'coop_teleop_bringup.cli', 'sweep', str(grid_file), '--out',
                              str(out), '--scheduler', address, '--no-progress'],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        victim, deadline = None, time.monotonic() + 120
        while victim is None and sweep.poll() is None and time.monotonic() < deadline:
            victim = _busy_worker(address)
            time.sleep(0.1)
        assert victim is not None, 'no worker ever ran a point'
        os.kill(workers[victim].pid, signal.SIGKILL)
        workers[victim].wait()
        stdout, stderr = sweep.communicate(timeout=300)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
    assert sweep.returncode == 0, stderr
    rows = read_table(out / 'results.csv')
    assert sorted(r['key'] for r in rows) == sorted(r['key'] for r in read_table(one_worker / 'results.csv'))
    assert without_wall_time(rows) == without_wall_time(read_table(one_worker / 'results.csv'))
