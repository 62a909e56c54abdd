"""The host resources a test process picks for itself — DDS domains and TCP port blocks — and the
lock that keeps a test marked ``exclusive`` alone on the machine among pytest-xdist workers.

A resource is held through a lock file in the runner's lock folder (isolation.lock_dir), locked
with ``flock`` for the rest of the process's life: the domains share their files with
isolation.claim_domain, so no two pytest processes (xdist workers or separate runs of this
user), and no multi-process coop-teleop run, ever get the same one. Each pick is a ``preferred``
value derived from the process id, as a plain pytest run picks it; the next free one follows
when another process holds it. The same ``preferred`` in one process gives the same resource,
two different ones give two different resources.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

from coop_teleop_bringup.isolation import DOMAIN_RANGE, lock_dir, lock_file

# TCP port blocks of the bridge tests: 10 ports each from BASE_PORT, loopback only.
BASE_PORT = 62200
PORT_BLOCKS = 10
PORT_BLOCK_SIZE = 10

_held: dict[tuple[str, int], int] = {}      # (kind, preferred) -> the resource held for it
_fds: list[int] = []                         # the open lock files: closing one drops its lock


def _try_lock(name: str) -> bool:
    fd = lock_file(name)
    if fd is None:
        return False
    _fds.append(fd)
    return True


def _hold(kind: str, preferred: int, candidates: list[int], file_name) -> int:
    key = (kind, preferred)
    if key not in _held:
        first = candidates.index(preferred)
        for c in candidates[first:] + candidates[:first]:
            if _try_lock(file_name(c)):
                _held[key] = c
                break
        else:
            raise RuntimeError(f'no free {kind} among {candidates[0]}-{candidates[-1]}: every one is held by '
                               f'another process of this user (lock files in {lock_dir()})')
    return _held[key]


def domain(preferred: int) -> int:
    """A DDS domain (1-101) held by this process: ``preferred`` unless another process holds it."""
    return _hold('DDS domain', preferred, list(DOMAIN_RANGE), lambda d: f'domain-{d}.lock')


def holds_domain(domain_id: int) -> bool:
    """Whether this process holds ``domain_id`` (picked through :func:`domain`)."""
    return ('DDS domain', domain_id) in {(kind, held) for (kind, _), held in _held.items()}


def port_block(preferred: int) -> int:
    """The first of PORT_BLOCK_SIZE TCP ports held by this process, block ``preferred`` (0-9) unless
    another process holds it."""
    block = _hold('TCP port block', preferred, list(range(PORT_BLOCKS)), lambda b: f'tcp-{BASE_PORT + b * 10}.lock')
    return BASE_PORT + block * PORT_BLOCK_SIZE


def xdist_workers() -> int:
    """How many pytest-xdist workers run this suite (1 without xdist or with ``-n 0``)."""
    return int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1')) if os.environ.get('PYTEST_XDIST_WORKER') else 1


@contextlib.contextmanager
def machine_share(folder: Path, exclusive: bool):
    """Hold a share of the machine among the workers of one test run (their lock files in ``folder``)
    while the block runs: ``exclusive`` waits until no other worker is inside a test and keeps them
    out until it ends; a shared one runs beside other shared ones. The gate, taken before the room,
    lets a waiting exclusive test in before shared tests that ask after it (flock alone does not
    queue, and workers that go from test to test would starve it)."""
    gate = os.open(folder / 'xdist-gate.lock', os.O_RDWR | os.O_CREAT, 0o600)
    room = os.open(folder / 'xdist-room.lock', os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(gate, fcntl.LOCK_EX)
        fcntl.flock(room, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        if not exclusive:
            fcntl.flock(gate, fcntl.LOCK_UN)
        yield
    finally:
        os.close(room)
        os.close(gate)
