"""A bound on how long a node process may take to end once it has stopped.

After a node has stopped and sent its last safe command, what is left is tearing down its DDS
endpoints and the interpreter. Fast DDS 2.14 (the Jazzy wheels) can deadlock there: its event
thread, asserting the AUTOMATIC liveliness that every coop_teleop publisher offers, waits for
the discovery (PDP) mutex, which a receive thread holds while it removes a peer's writer and
waits for the event thread to go idle; destroying an endpoint then waits for the event thread
forever. When the whole graph stops at once (Ctrl-C under ``ros2 launch``) peers remove their
writers at the same moment, and about one process stop in fifty hung this way on a loaded
machine (``gdb -p PID -batch -ex 'thread apply all bt'`` shows the three threads).

The main thread is then blocked inside the middleware holding the GIL, so no Python thread
or signal handler can run. :func:`end_process_after` therefore arms two timers that need
neither: faulthandler's watchdog, which prints every thread's Python stack to stderr
(``Timeout (0:00:04)!`` and the stacks: where it hung), and a POSIX timer whose expiry
calls libc's ``_exit(0)`` on a thread of libc's own (``timer_create`` with
``SIGEV_THREAD``). A teardown that finishes in time leaves the process before either fires.
The exit code is the one the process would have had (0 after a stop: the node has done what
stopping asks of it); the log says the teardown was cut short.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import faulthandler
import sys

# a normal teardown takes well under a second, a few on a loaded machine; cutting a slow one short loses
# nothing (the peers see the process go as after a kill). Under ros2 launch, whose default is 5 s from
# SIGINT to SIGTERM and 5 s more to SIGKILL, the bound ends a hung process before launch kills it.
TEARDOWN_TIMEOUT_S = 4.0

_SIGEV_THREAD = 2
_CLOCK_MONOTONIC = 1


class _SigEvent(ctypes.Structure):
    """``struct sigevent`` of glibc on 64-bit Linux (64 bytes), for SIGEV_THREAD."""
    _fields_ = [('value', ctypes.c_void_p), ('signo', ctypes.c_int), ('notify', ctypes.c_int),
                ('function', ctypes.c_void_p), ('attribute', ctypes.c_void_p), ('_pad', ctypes.c_int * 8)]


class _TimeSpec(ctypes.Structure):
    _fields_ = [('sec', ctypes.c_long), ('nsec', ctypes.c_long)]


class _ITimerSpec(ctypes.Structure):
    _fields_ = [('interval', _TimeSpec), ('value', _TimeSpec)]


_armed: list = []   # the timer ids, kept for the life of the process


def _libc():
    """The C library with ``timer_create`` (in libc from glibc 2.34, in librt before)."""
    for name in (None, ctypes.util.find_library('rt')):
        lib = ctypes.CDLL(name, use_errno=True)
        if hasattr(lib, 'timer_create'):
            return lib
    raise OSError('no timer_create in this C library')


def end_process_after(seconds: float = TEARDOWN_TIMEOUT_S, code: int = 0) -> bool:
    """End this process with exit code ``code`` ``seconds`` from now unless it has ended before,
    printing every thread's stack to stderr first. Only for a process's last steps (a node's
    teardown): nothing disarms it. False where the platform has no POSIX timers (then
    nothing is armed)."""
    if not seconds > 0:
        raise ValueError(f'seconds must be > 0, got {seconds}')
    if not 0 <= code <= 255:
        raise ValueError(f'code must be an exit code 0-255, got {code}')
    try:
        libc = _libc()
    except OSError:
        return False
    event = _SigEvent(value=code or None, notify=_SIGEV_THREAD,
                      function=ctypes.cast(libc._exit, ctypes.c_void_p).value)
    timer = ctypes.c_void_p()
    if libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)) != 0:
        return False
    fire = seconds + 0.5            # the stacks first, then the exit
    spec = _ITimerSpec(value=_TimeSpec(int(fire), int((fire % 1) * 1e9)))
    if libc.timer_settime(timer, 0, ctypes.byref(spec), None) != 0:
        return False
    _armed.append(timer)
    faulthandler.dump_traceback_later(seconds, exit=False, file=sys.stderr)
    return True
