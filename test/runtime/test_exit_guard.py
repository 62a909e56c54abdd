"""The bound on a node process's last steps (coop_teleop_runtime.exit_guard): a process blocked
inside a C call that holds the GIL (as a Fast DDS teardown deadlock does) still ends, with the
exit code it was given and every thread's stack on stderr; a process that ends in time keeps
its own exit code and prints nothing."""

import math
import subprocess
import sys
import textwrap

import pytest

from coop_teleop_runtime.exit_guard import end_process_after


def _run(body: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    code = 'from coop_teleop_runtime.exit_guard import end_process_after\n' + textwrap.dedent(body)
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=timeout_s)


# libc's sleep through PyDLL keeps the GIL for its whole length: no Python thread or signal
# handler can run meanwhile, as when the middleware deadlocks under a destroy call
BLOCKED = """
import ctypes
assert end_process_after({seconds}, code={code})
ctypes.PyDLL(None).sleep(600)
raise SystemExit(99)
"""


@pytest.mark.parametrize('code', [0, 3])
def test_a_process_blocked_holding_the_gil_ends_with_its_code_and_its_stacks(code):
    proc = _run(BLOCKED.format(seconds=0.5, code=code))
    assert proc.returncode == code, proc.stderr
    assert 'Timeout (0:00:00.500000)!' in proc.stderr, proc.stderr
    assert 'most recent call first' in proc.stderr and 'line 5 in <module>' in proc.stderr   # the sleep, proc.stderr
    assert 'Traceback' not in proc.stderr


def test_a_process_that_ends_in_time_keeps_its_exit_code_and_prints_nothing():
    proc = _run("""
        assert end_process_after(30.0, code=0)
        raise SystemExit(7)
    """)
    assert proc.returncode == 7
    assert proc.stderr == ''


@pytest.mark.parametrize('seconds, code', [(0.0, 0), (-1.0, 0), (math.nan, 0), (1.0, 256), (1.0, -1)])
def test_bad_arguments_are_refused_before_anything_is_armed(seconds, code):
    with pytest.raises(ValueError):
        end_process_after(seconds, code=code)
