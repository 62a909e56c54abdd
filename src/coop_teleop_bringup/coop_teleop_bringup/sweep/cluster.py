"""A Dask cluster on this machine's loopback, started as a user starts one on many machines
(``dask scheduler``, then ``dask worker`` processes pointed at it): for the tests and the
benchmark. docs/sweeps.md says how to start one across machines."""

from __future__ import annotations

import contextlib
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _stop(procs, grace_s: float = 5.0) -> None:
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()
    for proc in procs:
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def loopback_cluster(n_workers: int = 2, timeout_s: float = 120.0):
    """Yield ``(address, {worker name: Popen})``: a scheduler on 127.0.0.1 (a free port) and
    ``n_workers`` one-thread workers named w0, w1, ... without nannies (a killed worker stays
    dead); every process is ended on leaving, whatever happened."""
    from distributed import Client
    dask = str(Path(sys.executable).with_name('dask'))
    folder = Path(tempfile.mkdtemp(prefix='coop-teleop-dask-'))
    sched_file = folder / 'scheduler.json'
    common = ['--no-dashboard', '--host', '127.0.0.1']
    procs = []

    def start(name, args):
        procs.append(subprocess.Popen([dask, *args, *common], stdout=subprocess.DEVNULL, cwd=folder,
                                      stderr=open(folder / f'{name}.log', 'w')))
    try:
        start('scheduler', ['scheduler', '--port', '0', '--scheduler-file', str(sched_file)])
        for i in range(n_workers):
            start(f'w{i}', ['worker', '--scheduler-file', str(sched_file), '--nthreads', '1', '--no-nanny',
                            '--name', f'w{i}'])
        deadline = time.monotonic() + timeout_s
        while not sched_file.exists():
            if time.monotonic() > deadline or procs[0].poll() is not None:
                raise RuntimeError(f'the Dask scheduler did not start: {(folder / "scheduler.log").read_text()}')
            time.sleep(0.1)
        with Client(scheduler_file=str(sched_file), timeout=f'{timeout_s}s') as client:
            client.wait_for_workers(n_workers, timeout=timeout_s)
            address = client.scheduler.address
        yield address, {f'w{i}': p for i, p in enumerate(procs[1:])}
    finally:
        _stop(procs)
        shutil.rmtree(folder, ignore_errors=True)
