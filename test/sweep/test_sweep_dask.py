"""The sweep on a real Dask cluster on loopback: a scheduler and two worker processes started
here, as a user starts them (``dask scheduler`` / ``dask worker``), torn down whatever the
tests do. The same grid gives the local pool's table; a worker killed while it runs a point
still leaves every point in the table once, with the same figures."""

import os
import signal

import pytest

from conftest import N_POINTS, read_table, sweep_cli, sweep_in_child, without_wall_time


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

    def kill_a_busy_worker(_sweep) -> bool:
        victim = _busy_worker(address)
        if victim is not None:
            os.kill(workers[victim].pid, signal.SIGKILL)
            workers[victim].wait()
        return victim is not None
    out = tmp_path / 'killed'
    code, _, stderr = sweep_in_child([grid_file, '--out', out, '--scheduler', address], kill_a_busy_worker)
    assert code == 0, stderr
    rows = read_table(out / 'results.csv')
    assert sorted(r['key'] for r in rows) == sorted(r['key'] for r in read_table(one_worker / 'results.csv'))
    assert without_wall_time(rows) == without_wall_time(read_table(one_worker / 'results.csv'))
