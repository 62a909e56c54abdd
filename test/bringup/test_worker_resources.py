"""What keeps parallel test processes (pytest-xdist workers) apart (test/worker_resources.py):

* a DDS domain or TCP port block one test process holds is never another's, and the runner's
  domain claim for a multi-process run skips it;
* an exclusive share of the machine waits for the shared ones inside, keeps later ones out
  until it ends, and is not starved by them.

Each share is held by a real process; a process waits at a lock when /proc/locks shows its
blocked request, not after some time.
"""

import os
import select
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import worker_resources
from coop_teleop_bringup import isolation

TEST_DIR = str(Path(__file__).resolve().parents[1])
TIMEOUT_S = 120.0           # a generous bound for a loaded machine; the predicates are what is awaited


def _python(code: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', f'import sys; sys.path.insert(0, {TEST_DIR!r})\n' + code],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def _line(proc: subprocess.Popen, timeout: float = TIMEOUT_S) -> str:
    """The next line the process prints ('' if none comes within ``timeout``)."""
    ready = select.select([proc.stdout], [], [], timeout)[0]
    return proc.stdout.readline().strip() if ready else ''


def _until(predicate) -> bool:
    end = time.monotonic() + TIMEOUT_S
    while not predicate():
        if time.monotonic() > end:
            return False
        time.sleep(0.02)
    return True


def test_a_held_domain_or_port_block_is_no_other_process_s():
    preferred = 1 + os.getpid() % 101
    mine, block = worker_resources.domain(preferred), worker_resources.port_block(os.getpid() % 9)
    assert worker_resources.domain(preferred) == mine                    # the same pick, the same domain
    assert worker_resources.domain(preferred % 101 + 1) != mine                 # another pick, another one
    other = _python(textwrap.dedent(f'''
        import worker_resources
        print(worker_resources.domain({mine}), worker_resources.port_block({(block - 62200) // 10}), flush=True)
        sys.stdin.readline()
    '''))
    try:
        theirs = _line(other).split()
        assert len(theirs) == 2 and int(theirs[0]) != mine and int(theirs[1]) != block, theirs
        assert 1 <= int(theirs[0]) <= 101 and 62200 <= int(theirs[1]) <= 62290
        # a multi-process run of the runner does not take a domain a test process holds
        for held in (mine, int(theirs[0])):
            with pytest.raises(RuntimeError, match='no free DDS domain'):
                isolation.claim_domain(candidates=[held], listen_s=0.0)
    finally:
        other.communicate(input='\n', timeout=60)


def test_make_ros_takes_only_a_domain_this_process_holds(make_ros):
    with pytest.raises(ValueError, match='pick the domain with worker_resources.domain'):
        make_ros(next(d for d in isolation.DOMAIN_RANGE if not worker_resources.holds_domain(d)))
    held = worker_resources.domain(1 + (os.getpid() + 3) % 101)
    assert worker_resources.holds_domain(held) and make_ros(held).domain_id == held


SHARE = '''
from pathlib import Path
import worker_resources
with worker_resources.machine_share(Path({folder!r}), {exclusive!r}):
    print('in', flush=True)
    sys.stdin.readline()
print('out', flush=True)
'''


def _blocked_on(path: Path) -> int:
    """How many flock requests on ``path`` wait (the '->' lines of /proc/locks)."""
    inode = str(path.stat().st_ino)
    return sum(1 for line in Path('/proc/locks').read_text().splitlines()
               if '->' in line.split() and line.split()[-3].rsplit(':', 1)[-1] == inode)


def test_an_exclusive_share_waits_for_the_shared_ones_and_keeps_later_ones_out(tmp_path):
    def share(exclusive):
        return _python(SHARE.format(folder=str(tmp_path), exclusive=exclusive))
    first = share(False)
    procs = [first]
    try:
        assert _line(first) == 'in'
        alone = share(True)
        procs.append(alone)
        assert _until(lambda: _blocked_on(tmp_path / 'xdist-room.lock') == 1)     # waits for the shared one
        later = share(False)
        procs.append(later)
        assert _until(lambda: _blocked_on(tmp_path / 'xdist-gate.lock') == 1)     # queued behind the exclusive
        first.stdin.write('\n')
        first.stdin.flush()
        assert _line(first) == 'out' and _line(alone) == 'in'
        assert _blocked_on(tmp_path / 'xdist-gate.lock') == 1 and _line(later, timeout=0) == ''   # still out
        alone.stdin.write('\n')
        alone.stdin.flush()
        assert _line(alone) == 'out' and _line(later) == 'in'
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.communicate(input='\n', timeout=60)
