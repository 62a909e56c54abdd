"""``coop-teleop-keyboard``: a terminal keyboard as the master's gamepad.

Reads the keys of the terminal it runs in (cbreak mode: no echo, no line buffering, Ctrl-C
still a SIGINT) and publishes ``sensor_msgs/Joy`` on ``topics.JOY`` (or the mapping's
``topic``; ``--ros-args -r /joy:=/other`` remaps it) at ``rate_hz`` of wall time, laid out as
the master's joy mapping reads it (:mod:`.keyboard`: the keys, the hold times). So a run with
``master.operator.device=joy`` drives with it as it does with ``joy_node``.

Parameters: ``rate_hz`` (50), ``hold_s``, ``repeat_hold_s`` (:mod:`.keyboard`), and
``scenario_file`` / ``scenario_overrides`` to take the mapping (``master.operator.joy``) from
the scenario the master runs, when it is not the default one.

q, Ctrl-C, SIGINT, SIGTERM and a terminal that hangs up end it with exit code 0 after a last Joy
with everything let go (clutch released: the master's clutch opens at once rather than after its
stale timeout). The
terminal's mode is restored on every way out. Without a terminal on stdin it says so and exits
with code 2.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import time
import tty

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import Joy

from coop_teleop_msgs import topics
from coop_teleop_runtime.node_support import run_node

from .keyboard import HELP, HOLD_S, REPEAT_HOLD_S, KeyboardJoy, KeyDecoder

NAME = 'coop-teleop-keyboard'
EXIT_NO_TERMINAL = 2
LAST_JOY_ACK_S = 1.0     # how long the last Joy may wait for the reliable subscribers' acknowledgement


class Terminal:
    """A terminal file descriptor in cbreak mode until :meth:`restore` (idempotent)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.closed = False         # the terminal hung up: nothing more will come
        self._saved = termios.tcgetattr(fd)
        tty.setcbreak(fd, termios.TCSANOW)

    def restore(self) -> None:
        if self._saved is not None:
            saved, self._saved = self._saved, None
            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, saved)
            except termios.error:   # the terminal has gone: there is nothing left to restore
                pass

    def read(self) -> bytes:
        """What the terminal has for us now, without waiting (b'' if nothing)."""
        data = b''
        while select.select([self.fd], [], [], 0)[0]:
            try:
                chunk = os.read(self.fd, 1024)
            except OSError:         # EIO: the other end of a pseudo-terminal has closed
                chunk = b''
            if not chunk:           # end of input: the terminal hung up
                self.closed = True
                break
            data += chunk
        return data


def _mapping(node: Node):
    """``master.operator.joy`` of the scenario the parameters name, or the default mapping."""
    from coop_teleop_description.scenario import load_scenario
    from coop_teleop_description.scenario_model import JoyDevice
    node.declare_parameter('scenario_file', '', ParameterDescriptor(
        description='scenario whose master.operator.joy mapping to publish for (default: the default mapping)',
        read_only=True))
    node.declare_parameter('scenario_overrides', [''], ParameterDescriptor(
        description='key.sub=value overrides applied to that scenario', read_only=True))
    path = node.get_parameter('scenario_file').value
    if not path:
        return JoyDevice()
    overrides = [s for s in node.get_parameter('scenario_overrides').value if s]
    return load_scenario(path, overrides).master.operator.joy


class KeyboardNode(Node):
    """Every period: the keys that came in, then the Joy state now, published; the status line on change."""

    def __init__(self, terminal: Terminal, out=sys.stdout) -> None:
        super().__init__('keyboard')
        self.terminal, self.out = terminal, out
        rate = self._number('rate_hz', 50.0, 'Joy messages per second (wall clock)')
        hold = self._number('hold_s', HOLD_S, 'a first key press holds its axis or button this long [s]')
        repeat_hold = self._number('repeat_hold_s', REPEAT_HOLD_S, 'an autorepeat holds it at least this long [s]')
        if not 1.0 <= rate <= 1000.0:
            raise ValueError(f'rate_hz: must be in [1, 1000], got {rate}')
        mapping = _mapping(self)
        self.joy = KeyboardJoy(mapping, hold, repeat_hold)
        self.decoder = KeyDecoder()
        self.pub = self.create_publisher(Joy, mapping.topic or topics.JOY, 10)   # reliable, as joy_node's
        self._shown = None
        print(HELP, file=out)
        print(f'publishing sensor_msgs/Joy on {self.pub.topic_name} at {rate:g} Hz (deadman: button '
              f'{mapping.deadman_button})', file=out, flush=True)
        self.create_timer(1.0 / rate, self._tick)

    def _number(self, name: str, default: float, description: str) -> float:
        """A read-only number parameter; an integer is taken too (``-p hold_s:=1``)."""
        value = self.declare_parameter(name, default, ParameterDescriptor(
            description=description, read_only=True, dynamic_typing=True)).value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'{name}: must be a number, got {value!r}')
        return float(value)

    def _tick(self) -> None:
        data, now = self.terminal.read(), time.monotonic()
        if data:
            for key in self.decoder.feed(data):
                self.joy.press(key, now)
        else:
            self.decoder.flush()
        if self.terminal.closed:
            self.joy.quit = True    # no operator any more: let go (the last Joy) and end
        self.publish(now)

    def publish(self, now: float) -> None:
        msg = Joy()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.axes = self.joy.axes(now)
        msg.buttons = self.joy.buttons(now)
        self.pub.publish(msg)
        line = self.joy.status(now)
        if line != self._shown:
            self._show('\r' + line + '\x1b[K')
            self._shown = line

    def _show(self, text: str) -> None:
        if self.terminal.closed:
            return
        try:
            self.out.write(text)
            self.out.flush()
        except OSError:             # the terminal hung up between two reads
            self.terminal.closed = True

    def let_go(self) -> None:
        """The last Joy: nothing held, clutch released; then the terminal back as it was."""
        self.joy.release_all()
        self.publish(time.monotonic())
        self.pub.wait_for_all_acked(Duration(seconds=LAST_JOY_ACK_S))
        self._show('\n')
        self.terminal.restore()

    def destroy_node(self) -> None:
        self.terminal.restore()     # first: a teardown cut short (exit_guard) must not leave cbreak mode
        super().destroy_node()


def main(args=None) -> None:
    fd = sys.stdin.fileno()
    if not os.isatty(fd):
        print(f'{NAME}: stdin is not a terminal: run it in a terminal (it reads single key presses)',
              file=sys.stderr)
        raise SystemExit(EXIT_NO_TERMINAL)
    terminal = Terminal(fd)
    try:
        run_node(lambda: KeyboardNode(terminal), args, done=lambda node: node.joy.quit,
                 on_exit=lambda node: node.let_go())
    finally:
        terminal.restore()


if __name__ == '__main__':
    main()
