"""``coop-teleop-keyboard`` in a real terminal (a tmux pane) publishing to a real rclpy subscriber.

The executable runs in a tmux session of its own (a tmux server on a socket of its own, named
after this process and a random part) with a DDS domain this process holds; ``tmux send-keys``
types into it, and a ``sensor_msgs/Joy`` subscriber on that domain sees what each key did:
w -> +e2 (axis 1 = +1), d -> +e1 (axis 0 = -1: the master's default scale_e1 is -1), each back
to 0 after its hold; space -> the deadman (button 4) held from then on; + -> the grasp-up
button (3) for its hold; q -> a last Joy with everything let go, exit code 0, and the terminal
mode (``stty -g``, before and after, in the same pane) as it was. Ctrl-C typed into the
terminal (the terminal's SIGINT), SIGTERM, and a pseudo-terminal whose other end closes end it
the same way.

Every step waits for what it needs (a message, a file, a line in the pane) with a generous
timeout, never a fixed time: a slow machine makes it slower, not different.
"""

from __future__ import annotations

import os
import pty
import shlex
import shutil
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from rclpy.node import Node
from sensor_msgs.msg import Joy

from coop_teleop_msgs import topics

import worker_resources

EXE = Path(sys.executable).with_name('coop-teleop-keyboard')
START_TIMEOUT_S = 120    # start-up and DDS discovery on a loaded machine: a bound, not a wait
STEP_TIMEOUT_S = 60      # one key's effect
TMUX = shutil.which('tmux')
needs_tmux = pytest.mark.skipif(TMUX is None, reason='tmux is not installed: this test needs a real terminal, '
                                                     'a tmux pane')
# what the pane's shell needs to find and run the executable, and the test's DDS isolation
_ENV_PREFIXES = ('ROS_', 'RMW_', 'AMENT_', 'COOP_TELEOP_', 'PYTHON', 'FASTRTPS_', 'FASTDDS_')
_ENV_KEYS = ('PATH', 'HOME', 'VIRTUAL_ENV', 'LD_LIBRARY_PATH', 'TMPDIR', 'XDG_RUNTIME_DIR')


class JoyLog(Node):
    """Every Joy on topics.JOY, in arrival order, as (axes, buttons)."""

    def __init__(self, context) -> None:
        super().__init__('keyboard_listener', context=context)
        self.msgs: list[tuple[list[float], list[int]]] = []
        self.create_subscription(Joy, topics.JOY, lambda m: self.msgs.append((list(m.axes), list(m.buttons))), 100)

    def seen_after(self, start: int, predicate) -> int | None:
        """Index of the first message from ``start`` on for which ``predicate(axes, buttons)``, or None."""
        for i in range(start, len(self.msgs)):
            if predicate(*self.msgs[i]):
                return i
        return None


class KeyboardInTmux:
    """coop-teleop-keyboard started in a tmux pane by a bash script that records ``stty -g`` before and
    after it and its exit code; the tmux server (a socket of its own) is killed on leaving."""

    def __init__(self, folder: Path, domain_id: int) -> None:
        self.name = f'coop_kb_{os.getpid()}_{uuid.uuid4().hex[:8]}'
        # where tmux -L puts the server's socket, which stays behind when the server ends: removed on leaving
        self.socket = Path(os.environ.get('TMUX_TMPDIR') or '/tmp') / f'tmux-{os.getuid()}' / self.name
        self.folder = folder
        env = {k: v for k, v in os.environ.items() if k in _ENV_KEYS or k.startswith(_ENV_PREFIXES)}
        env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        exports = ''.join(f'export {k}={shlex.quote(v)}\n' for k, v in sorted(env.items()))
        f = {n: shlex.quote(str(folder / n)) for n in ('before', 'after', 'rc', 'stderr')}
        # the trap keeps bash going past a Ctrl-C (the child, not the shell, decides what it does);
        # the exit code is written last, so once it is there the mode after is too
        (folder / 'run.sh').write_text(
            f"{exports}trap 'true' INT\nstty -g > {f['before']}\n"
            f"{shlex.quote(str(EXE))} 2> {f['stderr']}\ncode=$?\nstty -g > {f['after']}\necho $code > {f['rc']}\n")

    def tmux(self, *args: str) -> str:
        return subprocess.run([TMUX, '-L', self.name, *args], capture_output=True, text=True, check=True,
                              timeout=30).stdout

    def __enter__(self) -> 'KeyboardInTmux':
        self.tmux('-f', '/dev/null', 'new-session', '-d', '-s', self.name, '-x', '200', '-y', '40',
                  f'bash {shlex.quote(str(self.folder / "run.sh"))}')
        return self

    def __exit__(self, *exc) -> None:
        subprocess.run([TMUX, '-L', self.name, 'kill-server'], capture_output=True, timeout=30)
        self.socket.unlink(missing_ok=True)

    def type(self, text: str) -> None:
        self.tmux('send-keys', '-t', self.name, '-l', text)

    def key(self, name: str) -> None:
        self.tmux('send-keys', '-t', self.name, name)

    def pane(self) -> str:
        try:
            return self.tmux('capture-pane', '-p', '-t', self.name)
        except subprocess.CalledProcessError:       # the session has ended
            return ''

    def keyboard_pid(self) -> int:
        """The process id of coop-teleop-keyboard (the child of the pane's bash)."""
        shell = int(self.tmux('display-message', '-p', '-t', self.name, '#{pane_pid}').strip())
        children = Path(f'/proc/{shell}/task/{shell}/children').read_text().split()
        assert len(children) == 1, f'the pane shell {shell} has children {children}'
        return int(children[0])

    def exit_code(self) -> int | None:
        rc = self.folder / 'rc'
        text = rc.read_text().strip() if rc.exists() else ''
        return int(text) if text else None

    def terminal_restored(self) -> bool:
        before, after = (self.folder / n for n in ('before', 'after'))
        return before.read_text().strip() == after.read_text().strip() != ''

    def stderr(self) -> str:
        p = self.folder / 'stderr'
        return p.read_text() if p.exists() else ''


@pytest.fixture
def listener(make_ros):
    ros = make_ros(worker_resources.domain(1 + (os.getpid() + 70) % 101))
    return ros, ros.add(JoyLog(ros.context))


def _wait(ros, predicate, what: str, kb: KeyboardInTmux, timeout: float = STEP_TIMEOUT_S):
    assert ros.spin_until(predicate, timeout), f'{what} within {timeout} s; pane:\n{kb.pane()}\nstderr:\n{kb.stderr()}'


def _started(ros, log: JoyLog, kb: KeyboardInTmux) -> None:
    _wait(ros, lambda: len(log.msgs) > 0, 'no Joy from the keyboard', kb, START_TIMEOUT_S)
    axes, buttons = log.msgs[0]
    assert len(axes) == 8 and len(buttons) == 11 and not any(axes) and not any(buttons)   # nothing held, released


def _ended_cleanly(ros, log: JoyLog, kb: KeyboardInTmux) -> None:
    _wait(ros, lambda: kb.exit_code() is not None, 'the keyboard did not end', kb)
    assert kb.exit_code() == 0, kb.stderr()
    assert kb.terminal_restored(), 'the terminal mode after the keyboard differs from before it'
    assert 'Traceback' not in kb.stderr(), kb.stderr()
    # acknowledged before the process ended, so it is here or about to be dispatched
    _wait(ros, lambda: not any(log.msgs[-1][0]) and not any(log.msgs[-1][1]),
          f'no last Joy with everything let go (last: {log.msgs[-1]})', kb)


@needs_tmux
def test_keys_drive_the_joy_as_the_master_reads_it_and_q_quits(listener, tmp_path):
    ros, log = listener
    with KeyboardInTmux(tmp_path, ros.domain_id) as kb:
        _started(ros, log, kb)
        pane = kb.pane()
        assert 'q / Ctrl-C' in pane and 'publishing sensor_msgs/Joy on /joy' in pane, pane

        def effect(key, held, what, gone=None):
            """Type ``key``; wait for a Joy with ``held``, then (``gone``) for one without it again."""
            start = len(log.msgs)
            kb.key(key) if key == 'Space' else kb.type(key)
            _wait(ros, lambda: log.seen_after(start, held) is not None, f'{key!r}: no Joy with {what}', kb)
            if gone is not None:
                i = log.seen_after(start, held)
                _wait(ros, lambda: log.seen_after(i, gone) is not None, f'{key!r}: {what} was not let go', kb)

        effect('w', lambda a, b: a[1] == 1.0 and a[0] == 0.0 and b[4] == 0, '+e2 (axis 1 = +1), deadman up',
               gone=lambda a, b: a[1] == 0.0)
        effect('d', lambda a, b: a[0] == -1.0 and a[1] == 0.0, '+e1 (axis 0 = -1)', gone=lambda a, b: a[0] == 0.0)
        effect('Space', lambda a, b: b[4] == 1, 'the deadman (button 4) held')
        engaged_at = log.seen_after(0, lambda a, b: b[4] == 1)
        _wait(ros, lambda: 'clutch ENGAGED' in kb.pane(), 'no status line with the clutch engaged', kb)
        effect('+', lambda a, b: b[3] == 1 and b[0] == 0 and b[4] == 1, 'grasp up (button 3)',
               gone=lambda a, b: b[3] == 0)
        kb.type('q')
        _ended_cleanly(ros, log, kb)
    engaged = log.msgs[engaged_at:-1]
    assert all(b[4] == 1 for _, b in engaged), 'the deadman dropped while the clutch was engaged'
    assert all(set(a) <= {-1.0, 0.0, 1.0} and set(b) <= {0, 1} for a, b in log.msgs)


@needs_tmux
@pytest.mark.parametrize('stop', ['Ctrl-C', 'SIGTERM'])
def test_ctrl_c_and_sigterm_end_it_cleanly(listener, tmp_path, stop):
    ros, log = listener
    with KeyboardInTmux(tmp_path, ros.domain_id) as kb:
        _started(ros, log, kb)
        kb.key('Space')
        _wait(ros, lambda: log.seen_after(0, lambda a, b: b[4] == 1) is not None, 'no deadman after space', kb)
        if stop == 'Ctrl-C':
            kb.key('C-c')
        else:
            os.kill(kb.keyboard_pid(), signal.SIGTERM)
        _ended_cleanly(ros, log, kb)


def test_a_terminal_that_hangs_up_ends_it_cleanly(listener, tmp_path):
    """The other end of its pseudo-terminal closes (a terminal window closed, an ssh link gone; not the
    process's controlling terminal, so no SIGHUP): a last Joy with everything let go, exit code 0."""
    ros, log = listener
    master, slave = pty.openpty()
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.Popen([str(EXE)], stdin=slave, stdout=slave, stderr=subprocess.PIPE, env=env, cwd=tmp_path,
                            start_new_session=True)
    os.close(slave)
    try:
        assert ros.spin_until(lambda: len(log.msgs) > 0, START_TIMEOUT_S), 'no Joy from the keyboard'
        os.write(master, b' ')                                # clutch engaged: the deadman held
        assert ros.spin_until(lambda: log.seen_after(0, lambda a, b: b[4] == 1) is not None, STEP_TIMEOUT_S), \
            'no Joy with the deadman held'
        os.close(master)
        master = None
        assert ros.spin_until(lambda: proc.poll() is not None, STEP_TIMEOUT_S), 'it did not end on the hang-up'
        err = proc.stderr.read().decode()
        assert proc.returncode == 0 and 'Traceback' not in err, err
        assert ros.spin_until(lambda: not any(log.msgs[-1][0]) and not any(log.msgs[-1][1]), STEP_TIMEOUT_S), \
            f'no last Joy with everything let go (last: {log.msgs[-1]})'
    finally:
        if master is not None:
            os.close(master)
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)


def test_without_a_terminal_it_says_so_and_exits_2(tmp_path):
    proc = subprocess.run([str(EXE)], stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60,
                          cwd=tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'stdin is not a terminal' in proc.stderr and 'Traceback' not in proc.stderr, proc.stderr
