"""Running the points: one function a worker calls, and two pools that call it.

:func:`run_point` runs one point through the public runner (``runner.run``, the same as
``coop-teleop run --engine floor``) in a scratch folder and returns its summary, or the
status and error of a point whose scenario is invalid or whose run failed.

:class:`LocalPool` is a process pool on this machine (spawned processes, each in its own
process group so that a Ctrl-C reaches only the sweep). A worker that dies breaks the pool:
the points that were in it are run again in a new pool, up to :data:`ATTEMPTS` times.
:class:`DaskPool` submits the points to a ``distributed`` scheduler; the scheduler runs a
point again on another worker when its worker dies (up to its ``allowed-failures``).
Both run a list of points until every one has a result or ``stop()`` is true, calling
``on_result(point, result)`` in this process as each point ends, and return the points
without a result.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ATTEMPTS = 3        # runs of a point whose worker died each time before it is a failed row
POLL_S = 0.2        # how often the pools look at stop() while they wait


def _one_line(exc: BaseException, with_type: bool = True) -> str:
    return ' '.join((f'{type(exc).__name__}: {exc}' if with_type else str(exc)).split())


def run_point(base: str, overrides: list[str], engine: str, scratch: str | None = None) -> dict:
    """Run one point; ``{'status': 'ok', 'summary': ...}``, or ``'invalid'`` (a ScenarioError: the
    point's values do not make a valid scenario), ``'failed'`` (the run raised) or
    ``'interrupted'`` (a signal ended the run early: not a result), each with ``error``.
    The run's folder is ``scratch`` (a new temporary one if None), removed afterwards."""
    from coop_teleop_description.scenario import ScenarioError
    from ..runner import run
    t0 = time.monotonic()
    out = Path(scratch) if scratch else Path(tempfile.mkdtemp(prefix='coop-teleop-point-'))
    try:
        with open(os.devnull, 'w') as quiet, contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(quiet):
            summary = run(base, out, overrides, engine=engine, progress=False, plots=False, bag=False,
                          snapshots=False)
    except ScenarioError as exc:
        return {'status': 'invalid', 'error': _one_line(exc, with_type=False), 'wall_time_s': time.monotonic() - t0}
    except Exception as exc:                      # a run that fails is a row, not a dead sweep
        return {'status': 'failed', 'error': _one_line(exc), 'wall_time_s': time.monotonic() - t0}
    finally:
        shutil.rmtree(out, ignore_errors=True)
    if summary.get('interrupted'):
        return {'status': 'interrupted', 'error': f'stopped by {summary.get("stopped_by", "a signal")}',
                'wall_time_s': time.monotonic() - t0}
    summary.pop('out_dir', None)
    return {'status': 'ok', 'error': '', 'summary': summary, 'wall_time_s': time.monotonic() - t0}


def _worker_init() -> None:
    """A local worker leaves Ctrl-C to the sweep (its own process group; SIGINT ignored) and the
    terminal to its progress bar (what the libraries print at file-descriptor level, e.g. the
    graph engine's node logs, goes to /dev/null; a point's error is in its row)."""
    import signal
    os.setpgrp()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    quiet = os.open(os.devnull, os.O_WRONLY)
    os.dup2(quiet, 1)
    os.dup2(quiet, 2)
    os.close(quiet)


def _died(attempts: int) -> dict:
    return {'status': 'failed', 'error': f'the worker process died {attempts} times running this point',
            'wall_time_s': 0.0}


class LocalPool:
    """``workers`` processes on this machine; the points' run folders go under ``scratch``."""

    def __init__(self, workers: int, scratch: Path) -> None:
        self.workers, self.scratch = max(1, int(workers)), Path(scratch)
        self.description = f'{self.workers} local worker{"s" * (self.workers > 1)}'
        self._pool = None
        self._stopped = False

    def _new_pool(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        return ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context('spawn'),
                                   initializer=_worker_init)

    def run(self, points, args, on_result, stop) -> list:
        """Run ``points`` (``args(point)``: run_point's base, overrides, engine); see the module."""
        import multiprocessing
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool
        pending, attempts = list(points), {}
        while pending and not stop():
            self._pool = self._pool or self._new_pool()
            futures = {self._pool.submit(run_point, *args(p), str(self.scratch / p.key)): p for p in pending}
            pending, broken = [], False
            while futures and not stop():
                done, _ = wait(futures, timeout=POLL_S, return_when=FIRST_COMPLETED)
                for fut in done:
                    point = futures.pop(fut)
                    try:
                        result = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        attempts[point.key] = attempts.get(point.key, 0) + 1
                        if attempts[point.key] < ATTEMPTS:
                            pending.append(point)
                            continue
                        result = _died(attempts[point.key])
                    on_result(point, result)
            if broken:
                # the broken pool's manager joins every worker, and a surviving one that waits on
                # the pool's call queue never ends by itself (seen with Python 3.12.1): end them
                for proc in multiprocessing.active_children():
                    proc.kill()
                self._pool.shutdown(wait=True)
                self._pool = None
                print(f'coop-teleop sweep: a worker process died; {len(pending)} point(s) run again in a new pool',
                      file=sys.stderr)
            pending += list(futures.values())
        self._stopped = bool(pending)
        return pending

    def close(self) -> None:
        """End the workers; after a stop at once (a point still running has no result: it runs next time)."""
        import multiprocessing
        if self._pool is not None:
            self._pool.shutdown(wait=not self._stopped, cancel_futures=True)
            for proc in multiprocessing.active_children() if self._stopped else ():
                proc.kill()
                proc.join()
            self._pool = None
        shutil.rmtree(self.scratch, ignore_errors=True)


class DaskPool:
    """The workers of a ``distributed`` scheduler at ``address`` (e.g. tcp://host:8786)."""

    def __init__(self, address: str) -> None:
        from distributed import Client
        self.client = Client(address, timeout='20s')
        n = len(self.client.scheduler_info(n_workers=-1).get('workers', {}))
        self.description = f'Dask scheduler {address} ({n} worker{"s" * (n != 1)} at the start)'

    def run(self, points, args, on_result, stop) -> list:
        from distributed import wait
        futures = {self.client.submit(run_point, *args(p), key=f'coop-teleop-point-{p.key}', pure=False): p
                   for p in points}
        while futures and not stop():
            try:
                done = wait(list(futures), timeout=POLL_S, return_when='FIRST_COMPLETED').done
            except TimeoutError:
                continue
            for fut in done:
                point = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as exc:       # KilledWorker: its workers died ATTEMPTS-ish times
                    result = {'status': 'failed', 'error': _one_line(exc), 'wall_time_s': 0.0}
                on_result(point, result)
                fut.release()
        if futures:
            self.client.cancel(list(futures))
        return list(futures.values())

    def close(self) -> None:
        self.client.close()


def make_pool(workers: int, scheduler: str | None, scratch: Path):
    return DaskPool(scheduler) if scheduler else LocalPool(workers, scratch)
