"""The safe states a core of the loop can be in, and the one blend that leaves them.

ROS-free: the cores (slave tank side, arm controllers, plant world, master) own
a :class:`SafeStateMachine` and a :class:`Ramp`; the nodes only publish
what the machine reports (``/diagnostics``, see ``convert.diagnostic_array``).

The states are the ones the loop really has:

- ``WAITING``: nothing from the peer yet (no master command before the first
  one arrives; a plant that has not started): hold, do not squeeze or let go
  on a guess.
- ``RUNNING``: the control law is in charge.
- ``PEER_LOST``: a peer is gone or its input is stale (link outage, master
  lost through liveliness, an unexpected publisher, an arm whose command did
  not come): the safe command (velocity falls to zero, or the brake hold) is
  served.
- ``HOLDING``: the operator opened the clutch: the slaves are sent zero
  velocity and the grasp force they last had, nothing is reflected.
- ``FILLING``: a restarted slave tank brakes every arm until SETP has filled
  it to its desired level (a restart brings no energy in).
- ``BLENDING``: the way back: from the safe command to the law, over a smooth
  step (:class:`Ramp`), so that nothing jumps.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Callable


class SafeState(enum.Enum):
    WAITING = 'waiting'
    RUNNING = 'running'
    PEER_LOST = 'peer_lost'
    FILLING = 'filling'
    BLENDING = 'blending'
    HOLDING = 'holding'


def smooth_step(s: float) -> float:
    """3s² − 2s³ on [0, 1]: value and slope continuous at both ends (no kink)."""
    return s * s * (3.0 - 2.0 * s)


def linear(s: float) -> float:
    return s


class Ramp:
    """A blend factor rising from 0 to 1 over ``duration_s`` in samples of ``dt``.

    :meth:`advance` moves the ramp one sample on and returns ``shape`` of its
    position (the smooth step by default, :func:`linear` for a straight blend);
    :meth:`restart` puts it back to 0. A ramp starts ``done`` (factor 1) unless
    ``start=0``. ``duration_s`` may be changed between samples (a run-time
    parameter); a duration shorter than one sample finishes in one sample.
    """

    def __init__(self, duration_s: float, dt: float, start: float = 1.0, shape=smooth_step) -> None:
        if not dt > 0:
            raise ValueError(f'dt must be > 0, got {dt!r}')
        self.duration_s = max(float(duration_s), 1e-9)
        self.dt = float(dt)
        self.s = float(start)
        self.shape = shape

    @property
    def done(self) -> bool:
        return self.s >= 1.0

    def restart(self) -> None:
        self.s = 0.0

    def advance(self) -> float:
        self.s = min(1.0, self.s + self.dt / self.duration_s)
        return self.shape(self.s)

    @property
    def value(self) -> float:
        """The shaped factor at the current position, without moving on."""
        return self.shape(self.s)


@dataclass(frozen=True)
class Transition:
    t_ns: int
    before: SafeState
    after: SafeState
    reason: str


class SafeStateMachine:
    """One state per core, every change of it reported once.

    ``on_transition(transition)`` (optional) is called exactly once per change
    (a node logs it and publishes it on ``/diagnostics``); setting the state it
    already has is not a transition. ``history`` keeps every transition for
    the run's summary.
    """

    def __init__(self, name: str, initial: SafeState = SafeState.RUNNING,
                 on_transition: Callable[[Transition], None] | None = None) -> None:
        self.name = name
        self.state = initial
        self.on_transition = on_transition
        self.history: list[Transition] = []

    def to(self, state: SafeState, t_ns: int, reason: str = '') -> bool:
        """Enter ``state`` at ``t_ns``; True if that was a change."""
        if state is self.state:
            return False
        tr = Transition(int(t_ns), self.state, state, reason)
        self.state = state
        self.history.append(tr)
        if self.on_transition is not None:
            self.on_transition(tr)
        return True

    @property
    def safe(self) -> bool:
        """True in every state but RUNNING: the law is not (fully) in charge."""
        return self.state is not SafeState.RUNNING

    def as_dict(self) -> dict:
        return {'state': self.state.value,
                'transitions': [{'t_s': tr.t_ns * 1e-9, 'from': tr.before.value, 'to': tr.after.value,
                                 'reason': tr.reason} for tr in self.history]}
