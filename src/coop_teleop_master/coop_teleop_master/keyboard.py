"""A keyboard as a gamepad (ROS-free): terminal key bytes -> the ``sensor_msgs/Joy`` state the
master's joy device reads (``master.operator.device: joy``, :mod:`.devices`).

The state is laid out as the master's joy mapping expects (``JoyDevice``, its defaults unless
another mapping is given), so the keyboard drives the master without any change there:

* w / Up, s / Down: the virtual plane's +e2 / -e2; d / Right, a / Left: +e1 / -e1. A
  direction key puts the stick fully that way along its axis (the mapping's scale sign says
  which sign of the axis that is) and the other key of the axis takes over at once;
* + / = / PgUp, - / _ / PgDn: hold the grasp-up / grasp-down button, so the master raises or
  lowers the grasp force it asks for at its ``grasp_rate_N_s``, within its
  [``grasp_min_N``, ``grasp_max_N``]; with the mapping's ``grasp_axis`` the key puts that axis
  at +1 / -1 instead;
* space: toggles the clutch: engaged = the deadman button held, so the operator drives;
  released = deadman up, the master's clutch opens and the slaves hold. It starts released;
* q, Ctrl-C (the byte, when the terminal does not turn it into SIGINT): quit.

A terminal reports key presses, never releases: a held key arrives once, then, after the
terminal's autorepeat delay, again at its repeat rate. So a key holds its axis or button for
``hold_s`` after a first press (longer than the usual autorepeat delays, 250-660 ms), and a
repeat (the same key again while it holds) extends that to at least ``repeat_hold_s`` after
the repeat, which is short: the axis falls back to 0 soon after the key is let go.
Time is injected (seconds, any monotonic clock), so the expiry is testable without waiting.
"""

from __future__ import annotations

from dataclasses import dataclass

from coop_teleop_description.scenario_model import JoyDevice

from .devices import joy_sample

HOLD_S = 0.7            # a first press holds this long: past the terminal's autorepeat delay
REPEAT_HOLD_S = 0.2     # an autorepeat keeps holding this long: several repeat intervals (25-40 ms)

# key name -> what it does: ('axis', 'e1' | 'e2', +1 | -1), ('grasp', +1 | -1), ('clutch',), ('quit',)
KEY_ACTIONS = {
    'w': ('axis', 'e2', 1), 'up': ('axis', 'e2', 1), 's': ('axis', 'e2', -1), 'down': ('axis', 'e2', -1),
    'd': ('axis', 'e1', 1), 'right': ('axis', 'e1', 1), 'a': ('axis', 'e1', -1), 'left': ('axis', 'e1', -1),
    '+': ('grasp', 1), '=': ('grasp', 1), 'pgup': ('grasp', 1),
    '-': ('grasp', -1), '_': ('grasp', -1), 'pgdn': ('grasp', -1),
    ' ': ('clutch',), 'q': ('quit',), 'ctrl-c': ('quit',),
}

# escape sequences of the keys above (xterm and VT100 forms; tmux and the Linux console send these)
_ESCAPES = {b'[A': 'up', b'[B': 'down', b'[C': 'right', b'[D': 'left',
            b'OA': 'up', b'OB': 'down', b'OC': 'right', b'OD': 'left',
            b'[5~': 'pgup', b'[6~': 'pgdn'}

HELP = """coop-teleop-keyboard: a keyboard as the master's gamepad (sensor_msgs/Joy)
  w a s d / arrows   object velocity +e2 -e1 -e2 +e1 (held while the key repeats)
  + / PgUp, - / PgDn grasp force up / down (while held, at the master's grasp rate)
  space              clutch: engage (drive) / release (the slaves hold); starts released
  q / Ctrl-C         quit"""


class KeyDecoder:
    """Bytes from a terminal in cbreak or raw mode -> key names (:data:`KEY_ACTIONS`, or the
    character itself for other printable keys; unknown escape sequences are dropped).

    An escape sequence split over two reads is completed by the next :meth:`feed`; one still
    incomplete when a read brings nothing (a lone Esc) is dropped by :meth:`flush`."""

    def __init__(self) -> None:
        self._pending = b''

    def feed(self, data: bytes) -> list[str]:
        buf, keys, i = self._pending + data, [], 0
        self._pending = b''
        while i < len(buf):
            c = buf[i:i + 1]
            if c == b'\x1b':
                rest = buf[i + 1:]
                if not rest or (rest[:1] in (b'[', b'O') and _incomplete(rest)):
                    self._pending = buf[i:]
                    break
                if rest[:1] in (b'[', b'O'):
                    n = _sequence_length(rest)
                    name = _ESCAPES.get(rest[:n])
                    if name is not None:
                        keys.append(name)
                    i += 1 + n
                else:
                    i += 1            # Esc then a plain key (Alt+key): the key alone
                continue
            if c == b'\x03':
                keys.append('ctrl-c')
            elif 32 <= c[0] < 127:
                keys.append(c.decode('ascii').lower())
            i += 1
        return keys

    def flush(self) -> None:
        self._pending = b''


def _sequence_length(rest: bytes) -> int:
    """Length of the CSI/SS3 sequence at the start of ``rest`` (after the Esc), final byte included."""
    if rest[:1] == b'O':
        return min(2, len(rest))
    for j in range(1, len(rest)):
        if 0x40 <= rest[j] <= 0x7e:   # a CSI sequence ends at its first byte in @..~
            return j + 1
    return len(rest)


def _incomplete(rest: bytes) -> bool:
    if rest[:1] == b'O':
        return len(rest) < 2
    return not any(0x40 <= b <= 0x7e for b in rest[1:])


@dataclass
class _Hold:
    value: int = 0          # +1, -1 or 0
    until: float = 0.0      # clock at which the value falls back to 0


class KeyboardJoy:
    """The gamepad state a keyboard holds: :meth:`press` keys at clock ``t``, read the Joy
    :meth:`axes` and :meth:`buttons` at clock ``t``."""

    def __init__(self, mapping: JoyDevice | None = None, hold_s: float = HOLD_S,
                 repeat_hold_s: float = REPEAT_HOLD_S, n_axes: int = 8, n_buttons: int = 11) -> None:
        if not (hold_s > 0 and repeat_hold_s > 0):
            raise ValueError(f'hold_s and repeat_hold_s must be > 0, got {hold_s}, {repeat_hold_s}')
        self.mapping = mapping = JoyDevice() if mapping is None else mapping
        used_axes = [i for i in (mapping.axis_e1, mapping.axis_e2, mapping.grasp_axis) if i is not None]
        used_buttons = [i for i in (mapping.deadman_button, mapping.grasp_up_button, mapping.grasp_down_button)
                        if i is not None]
        # at least as many as a common pad reports (xpad: 8 axes, 11 buttons), and all the mapping reads
        self.n_axes, self.n_buttons = max(n_axes, max(used_axes) + 1), max(n_buttons, max(used_buttons) + 1)
        self.hold_s, self.repeat_hold_s = float(hold_s), float(repeat_hold_s)
        self.holds = {'e1': _Hold(), 'e2': _Hold(), 'grasp': _Hold()}
        self.clutch_engaged = False
        self.quit = False

    def press(self, key: str, t: float) -> None:
        """One key press (a :class:`KeyDecoder` name) at clock ``t``; keys without an action are ignored."""
        action = KEY_ACTIONS.get(key)
        if action is None:
            return
        if action[0] == 'clutch':
            self.clutch_engaged = not self.clutch_engaged
        elif action[0] == 'quit':
            self.quit = True
        else:
            name, sign = (action[1], action[2]) if action[0] == 'axis' else ('grasp', action[1])
            h = self.holds[name]
            repeat = h.value == sign and t < h.until
            h.until = max(h.until, t + self.repeat_hold_s) if repeat else t + self.hold_s
            h.value = sign

    def value(self, name: str, t: float) -> int:
        """+1, -1 or 0: what ``name`` ('e1', 'e2', 'grasp') holds at clock ``t``."""
        h = self.holds[name]
        return h.value if t < h.until else 0

    def axes(self, t: float) -> list[float]:
        m, a = self.mapping, [0.0] * self.n_axes
        a[m.axis_e1] = _axis(self.value('e1', t), m.scale_e1)
        a[m.axis_e2] = _axis(self.value('e2', t), m.scale_e2)
        if m.grasp_axis is not None:
            a[m.grasp_axis] = float(self.value('grasp', t))
        return a

    def buttons(self, t: float) -> list[int]:
        m, b = self.mapping, [0] * self.n_buttons
        b[m.deadman_button] = int(self.clutch_engaged)
        g = self.value('grasp', t)
        if m.grasp_axis is None:
            for sign, i in ((1, m.grasp_up_button), (-1, m.grasp_down_button)):
                if i is not None and g == sign:
                    b[i] = 1
        return b

    def release_all(self) -> None:
        """Everything let go: no direction, no grasp change, clutch released (the last Joy at quit)."""
        for h in self.holds.values():
            h.value, h.until = 0, 0.0
        self.clutch_engaged = False

    def status(self, t: float) -> str:
        """One compact line: what the master makes of the state at ``t`` (its own mapping,
        :func:`.devices.joy_sample`): the velocity in (e1, e2) and the grasp rate asked for, and the clutch."""
        s = joy_sample(self.mapping, self.axes(t), self.buttons(t), 0)
        v = s.velocity + 0.0          # no -0.000 for a stick at rest on a negative scale
        clutch = 'ENGAGED (driving)' if self.clutch_engaged else 'released (slaves hold)'
        return (f'velocity (e1, e2) ({v[0]:+.3f}, {v[1]:+.3f}) m/s | '
                f'grasp {s.grasp_rate:+.1f} N/s | clutch {clutch}')


def _axis(direction: int, scale: float) -> float:
    """The stick deflection in [-1, 1] that asks for ``direction`` (+1, -1, 0) through ``scale``."""
    if direction == 0 or scale == 0:
        return 0.0
    return float(direction) if scale > 0 else -float(direction)
