"""Absolute wall-clock deadlines and their statistics, ROS-free (the plant's real-time mode).

Deadline i of a schedule started at t0 is t0 + i·period on a monotonic clock, never an
accumulation of sleeps, so the lateness of one tick does not carry into the next. A caller
woken at ``now`` (a timer, any wake-up will do) asks :meth:`Deadlines.due`:

* before the next deadline: nothing is due;
* otherwise one tick is due, that of the latest deadline passed (at least the expected one).
  The deadlines between the expected one and that one are missed: counted, never made up for
  (the graph does not run faster to catch up; what it could not do is reported).

So whenever a tick is served, ticks done + deadlines missed = deadlines passed.

:class:`LogHistogram` keeps the quantiles of a run of any length in bounded memory (1 %
relative resolution); :class:`InputAges` keeps, per input (an arm's command), how old the
input a tick applied was and whether it was fresh, held over (zero-order hold) or replaced
by the hold command. :func:`keeping_up` is the criterion the benchmark and the plant's
warning share.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

# a window of deadlines is kept up with when at most this fraction of them were missed
MAX_MISSED_FRACTION = 0.01


class LogHistogram:
    """Counts of positive samples in logarithmic bins (relative width ``rel``) between ``lo``
    and ``hi``; samples outside are counted in the first or last bin. The exact maximum and
    minimum are kept beside. Memory is fixed whatever the number of samples."""

    def __init__(self, lo: float = 1e-7, hi: float = 1e3, rel: float = 0.01) -> None:
        if not (0 < lo < hi) or not rel > 0:
            raise ValueError('LogHistogram: need 0 < lo < hi and rel > 0')
        self.lo, self.rel = lo, rel
        self._log_step = math.log1p(rel)
        self.counts = [0] * (int(math.ceil(math.log(hi / lo) / self._log_step)) + 1)
        self.n = 0
        self.max = -math.inf
        self.min = math.inf

    def add(self, x: float) -> None:
        x = float(x)
        if not math.isfinite(x):
            raise ValueError(f'LogHistogram: a non-finite sample {x}')
        i = 0 if x <= self.lo else min(int(math.log(x / self.lo) / self._log_step) + 1, len(self.counts) - 1)
        self.counts[i] += 1
        self.n += 1
        self.max = max(self.max, x)
        self.min = min(self.min, x)

    def quantile(self, q: float) -> float | None:
        """The q-quantile (0 ≤ q ≤ 1) to the bins' resolution (the upper edge of the bin of the
        ceil(q·n)-th sample, within [min, max]); None without samples."""
        if self.n == 0:
            return None
        rank = max(1, int(math.ceil(q * self.n)))
        seen = 0
        for i, c in enumerate(self.counts):
            seen += c
            if seen >= rank:
                edge = self.lo * math.exp(i * self._log_step)
                return min(max(edge, self.min), self.max)
        return self.max

    def summary(self) -> dict:
        """{'n', 'p50', 'p99', 'max'} (None without samples)."""
        return {'n': self.n, 'p50': self.quantile(0.5), 'p99': self.quantile(0.99),
                'max': self.max if self.n else None}


@dataclass(frozen=True)
class Due:
    """A tick to serve: the deadline it is for, the deadlines skipped before it, its lateness."""

    index: int              # deadline i (t0 + i·period)
    missed: int             # deadlines passed unserved since the previous tick
    late_s: float           # now - deadline i (negative: woken up to early_s before it)
    now: float              # the clock when it was found due


def keeping_up(missed: int, passed: int) -> bool:
    """At most :data:`MAX_MISSED_FRACTION` of ``passed`` deadlines missed."""
    return missed <= MAX_MISSED_FRACTION * passed


class Deadlines:
    """Deadlines t0 + i·period, i = 1, 2, ... (i = 0 is the start), and what was made of them.

    ``clock``: the monotonic clock read, in seconds (tests pass their own). ``early_s``
    (default 0): a wake-up up to this much before the expected deadline serves it, so that a
    timer whose phase is a little ahead of the schedule's does not skip a tick; never sooner
    than period - early_s after the previous tick (no catching up after a late one)."""

    def __init__(self, period_s: float, clock=time.monotonic, early_s: float = 0.0) -> None:
        if not (math.isfinite(period_s) and period_s > 0):
            raise ValueError(f'Deadlines: the period must be > 0, not {period_s}')
        self.period_s = float(period_s)
        self.clock = clock
        self.early_s = float(early_s)
        if not 0 <= self.early_s < self.period_s:
            raise ValueError('Deadlines: early_s must be in [0, period)')
        self.t0: float | None = None
        self.next_index = 1
        self.ticks = 0
        self.missed = 0
        self._last_start: float | None = None
        self.period = LogHistogram()        # time between the starts of successive ticks, s
        self.lateness = LogHistogram()      # how late each tick started after its deadline, s (≥ 0)
        self._window = (0, 0)               # (deadlines passed, missed) at the last window()

    def start(self) -> float:
        """Deadline 0 is now; the first tick is due one period later. Returns now."""
        self.t0 = float(self.clock())
        self._last_start = self.t0
        return self.t0

    def deadline(self, index: int) -> float:
        return self.t0 + index * self.period_s

    @property
    def passed(self) -> int:
        """Deadlines passed by the newest tick served (ticks + missed)."""
        return self.next_index - 1

    def due(self) -> Due | None:
        """The tick due now, if any (module docstring); records it as served."""
        if self.t0 is None:
            raise RuntimeError('Deadlines.due before start')
        now = self.clock()
        target = self.deadline(self.next_index)
        if now < target and (now < target - self.early_s or now - self._last_start < self.period_s - self.early_s):
            return None
        # (the 1e-9: a clock exactly at a deadline is at it, whatever the rounding of the division)
        index = max(self.next_index, int(math.floor((now - self.t0) / self.period_s + 1e-9)))
        missed = index - self.next_index
        self.missed += missed
        self.ticks += 1
        self.next_index = index + 1
        late = now - self.deadline(index)
        self.lateness.add(max(late, 0.0))
        self.period.add(now - self._last_start)
        self._last_start = now
        return Due(index, missed, late, now)

    def window(self) -> tuple[int, int]:
        """(deadlines passed, missed) since the previous call (the first: since the start)."""
        passed0, missed0 = self._window
        self._window = (self.passed, self.missed)
        return self.passed - passed0, self.missed - missed0

    def summary(self) -> dict:
        """The schedule's statistics (seconds): period and lateness p50/p99/max, ticks, missed."""
        return {'period_s': self.period_s, 'ticks': self.ticks, 'missed_deadlines': self.missed,
                'deadlines_passed': self.passed, 'period': self.period.summary(),
                'lateness': self.lateness.summary()}


class InputAges:
    """Per input (e.g. an arm's command): at each tick, the age of the newest value applied
    (``now`` - its arrival) and how it was used: ``fresh`` (arrived since the previous tick),
    ``reused`` (an older value held: zero-order hold) or ``held`` (none yet, or older than the
    stale limit: the caller's safe substitute)."""

    KINDS = ('fresh', 'reused', 'held')

    def __init__(self, names) -> None:
        self.ages = {n: LogHistogram() for n in names}
        self.counts = {n: dict.fromkeys(self.KINDS, 0) for n in names}

    def record(self, name: str, kind: str, age_s: float | None) -> None:
        if kind not in self.KINDS:
            raise ValueError(f'InputAges: kind {kind!r}, one of {self.KINDS}')
        self.counts[name][kind] += 1
        if age_s is not None:
            self.ages[name].add(max(age_s, 0.0))

    def summary(self) -> dict:
        return {n: {**self.counts[n], 'age': self.ages[n].summary()} for n in self.ages}


def classify(arrived_at: float | None, previous_tick_at: float, now: float, stale_s: float) -> str:
    """How a tick at ``now`` uses an input that arrived at ``arrived_at`` (None: never), the
    previous tick having been at ``previous_tick_at`` (:class:`InputAges` kinds)."""
    if arrived_at is None or now - arrived_at > stale_s:
        return 'held'
    return 'fresh' if arrived_at >= previous_tick_at else 'reused'


def statistics(deadlines: Deadlines, inputs: InputAges, **extra) -> dict:
    """The figures of a real-time run as one flat dict of numbers (what ``summary.json`` and the
    ``/diagnostics`` status carry alike): ticks, missed_deadlines, deadlines_passed, period_s,
    keeping_up, period_/lateness_{p50,p99,max}_s, and per input <name>_{fresh,reused,held} and
    <name>_age_{p50,p99,max}_s; then ``extra``."""
    d = deadlines.summary()
    out = {'ticks': d['ticks'], 'missed_deadlines': d['missed_deadlines'], 'deadlines_passed': d['deadlines_passed'],
           'period_s': d['period_s'], 'keeping_up': keeping_up(deadlines.missed, deadlines.passed)}
    for what in ('period', 'lateness'):
        out.update({f'{what}_{q}_s': d[what][q] for q in ('p50', 'p99', 'max')})
    for name, c in inputs.summary().items():
        out.update({f'{name}_{k}': c[k] for k in InputAges.KINDS})
        out.update({f'{name}_age_{q}_s': c['age'][q] for q in ('p50', 'p99', 'max')})
    out.update(extra)
    return out
