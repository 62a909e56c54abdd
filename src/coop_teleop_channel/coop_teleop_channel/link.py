"""Seeded, ROS-free models of a network link carrying opaque payloads.

A :class:`Link` is driven by simulated time in **integer nanoseconds**, so delays
are exact in sim time: a packet sent at ``t`` whose delay is ``d`` is returned
by the first ``poll(now)`` with ``now >= t + d``, never a tick early or late.
The relay node (written on top of this module) feeds it messages and publishes
what ``poll`` returns; tests drive it directly.

What happens to one ``send(now, payload)``, in this order:

1. **Outage**: if ``now`` lies in an outage window ``[start_s, end_s)`` (start
   inclusive, end exclusive) the packet is dropped (``dropped_outage``).
   Only packets *sent* during an outage are dropped; packets already in flight
   when an outage starts are still delivered (an outage models the sender's
   access link going down, not the loss of packets already past it).
2. **Loss**: ``'none'``; ``'bernoulli'``: lost independently with probability
   ``loss_p``; ``'gilbert_elliott'``: a two-state Markov chain (Good/Bad) that
   steps once per packet reaching this stage.  The packet is lost with
   probability ``loss_good`` or ``loss_bad`` according to the current state,
   then the state moves Good->Bad with ``p_good_to_bad`` or Bad->Good with
   ``p_bad_to_good``.  The chain starts in Good.  With ``loss_good=0`` and
   ``loss_bad=1`` loss bursts are geometric with mean length ``1/p_bad_to_good``
   and the long-run loss rate is ``p_gb / (p_gb + p_bg)``.
3. **Delay**: each copy draws its own delay: ``delay_s`` plus, if
   ``delay_max_s > delay_s``, a uniform draw over ``[delay_s, delay_max_s]``
   (whole nanoseconds, both ends included), plus zero-mean Gaussian jitter
   with standard deviation ``jitter_s``.  The jittered delay is clipped at 0
   only (a packet never arrives before it was sent); it is *not* clipped to
   ``delay_s``, which keeps the jitter zero-mean whenever ``jitter_s`` is small
   against the delay.  With ``jitter_s=0`` every delay lies in
   ``[delay_s, delay_max_s]`` exactly.
4. **Duplication**: with probability ``duplicate_p`` a second copy is
   scheduled, with its own delay draw (``duplicated`` counts the extra copies;
   a copy is never lost separately).
5. **Order**: with ``reorder=False`` the link is FIFO: a packet's delivery time
   is ``max(own due time, due time of the previously scheduled packet)``, so it
   is never delivered before one sent earlier (variable delay then shows up as
   head-of-line blocking).  With ``reorder=True`` each copy is due at its own
   time, so variable delay reorders packets.

``poll(now)`` returns every due payload in delivery-time order, ties in send
order.  Invariant: ``sent + duplicated == delivered + lost + dropped_outage +
in_flight``.

Determinism: the same config (seed) and the same calls give the same output.
Each link has its own ``numpy.random.Generator`` streams (one each for loss,
delay, jitter and duplication, spawned from ``SeedSequence(seed,
spawn_key=(stream,))``), so changing, say, ``duplicate_p`` does not change the
loss pattern, and two links built from the same config are independent when
given different ``stream`` numbers (e.g. 0 for master->slave, 1 for the way
back).  ``seed=None`` draws fresh OS entropy (not reproducible).
"""

from __future__ import annotations

import heapq
import numbers
import operator
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from coop_teleop_description.checks import real

__all__ = ['LOSS_MODELS', 'LinkConfig', 'LinkStats', 'Link']

LOSS_MODELS = ('none', 'bernoulli', 'gilbert_elliott')

_NS_PER_S = 1_000_000_000


def _s_to_ns(seconds: float) -> int:
    """Seconds -> whole nanoseconds (0.05 s -> exactly 50_000_000 ns)."""
    return int(round(seconds * _NS_PER_S))


@dataclass(frozen=True)
class LinkConfig:
    """Parameters of one direction of a link (see the module docstring for semantics).

    Times are in seconds; probabilities in [0, 1].  ``delay_max_s`` defaults to
    ``delay_s`` (constant delay).  ``outages`` is a sequence of ``[start_s,
    end_s]`` windows in sim time.  Parameters of a loss model other than the
    selected one must stay at their defaults (a set-but-ignored value is
    almost always a configuration mistake).  Invalid values raise ValueError
    naming the field.
    """

    delay_s: float = 0.0
    delay_max_s: float | None = None
    jitter_s: float = 0.0
    loss_model: str = 'none'
    loss_p: float = 0.0
    p_good_to_bad: float = 0.0
    p_bad_to_good: float = 1.0
    loss_good: float = 0.0
    loss_bad: float = 1.0
    duplicate_p: float = 0.0
    reorder: bool = False
    outages: tuple = ()
    seed: int | None = 0

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        set_('delay_s', real('LinkConfig.delay_s', self.delay_s, 0.0))
        set_('delay_max_s', self.delay_s if self.delay_max_s is None
             else real('LinkConfig.delay_max_s', self.delay_max_s, 0.0))
        if self.delay_max_s < self.delay_s:
            raise ValueError(f'LinkConfig.delay_max_s={self.delay_max_s} is below '
                             f'delay_s={self.delay_s}; variable delay is drawn in [delay_s, delay_max_s]')
        set_('jitter_s', real('LinkConfig.jitter_s', self.jitter_s, 0.0))
        if self.loss_model not in LOSS_MODELS:
            raise ValueError(f'LinkConfig.loss_model={self.loss_model!r} is not one of {LOSS_MODELS}')
        for name in ('loss_p', 'p_good_to_bad', 'p_bad_to_good', 'loss_good', 'loss_bad', 'duplicate_p'):
            set_(name, real(f'LinkConfig.{name}', getattr(self, name), 0.0, 1.0))
        defaults = {f.name: f.default for f in fields(self)}
        inactive = {'none': ('loss_p', 'p_good_to_bad', 'p_bad_to_good', 'loss_good', 'loss_bad'),
                    'bernoulli': ('p_good_to_bad', 'p_bad_to_good', 'loss_good', 'loss_bad'),
                    'gilbert_elliott': ('loss_p',)}[self.loss_model]
        for name in inactive:
            if getattr(self, name) != defaults[name]:
                hint = 'bernoulli' if name == 'loss_p' else 'gilbert_elliott'
                raise ValueError(f'LinkConfig.{name}={getattr(self, name)} has no effect with '
                                 f'loss_model={self.loss_model!r} (did you mean loss_model={hint!r}?)')
        if not isinstance(self.reorder, bool):
            raise ValueError(f'LinkConfig.reorder must be true or false, got {self.reorder!r}')
        set_('outages', self._check_outages(self.outages))
        if self.seed is not None:
            if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) or self.seed < 0:
                raise ValueError(f'LinkConfig.seed must be a non-negative integer or None, got {self.seed!r}')
            set_('seed', int(self.seed))

    @staticmethod
    def _check_outages(outages) -> tuple:
        if isinstance(outages, (str, bytes)) or not hasattr(outages, '__iter__'):
            raise ValueError(f'LinkConfig.outages must be a list of [start_s, end_s] pairs, got {outages!r}')
        out = []
        for i, window in enumerate(outages):
            if isinstance(window, (str, bytes)) or not hasattr(window, '__len__') or len(window) != 2:
                raise ValueError(f'LinkConfig.outages[{i}] must be a [start_s, end_s] pair, got {window!r}')
            start = real(f'LinkConfig.outages[{i}][0]', window[0], 0.0)
            end = real(f'LinkConfig.outages[{i}][1]', window[1], 0.0)
            if end <= start:
                raise ValueError(f'LinkConfig.outages[{i}]=[{start}, {end}]: end must be after start')
            out.append((start, end))
        return tuple(out)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> 'LinkConfig':
        """Build from a mapping (e.g. a YAML section); unknown keys raise ValueError naming them."""
        if not isinstance(d, Mapping):
            raise ValueError(f'link configuration must be a mapping, got {type(d).__name__}')
        known = [f.name for f in fields(cls)]
        unknown = sorted(str(k) for k in d if k not in known)
        if unknown:
            raise ValueError(f'unknown link configuration key(s) {unknown}; valid keys: {known}')
        return cls(**d)

    @classmethod
    def from_section(cls, link, seed: int) -> 'LinkConfig':
        """From one direction of the scenario's typed ``channel`` (scenario_model.Link); ``seed`` is
        used when the section gives none."""
        values = {k: v for k, v in dict(link).items() if v is not None}
        values.setdefault('seed', seed)
        return cls(**values)

    def to_dict(self) -> dict:
        """The inverse of from_dict (outages as lists, ready for YAML)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d['outages'] = [list(w) for w in self.outages]
        return d

    def expected_loss_rate(self) -> float:
        """Long-run fraction of packets (outside outages) lost by the loss model."""
        if self.loss_model == 'none':
            return 0.0
        if self.loss_model == 'bernoulli':
            return self.loss_p
        total = self.p_good_to_bad + self.p_bad_to_good
        pi_bad = self.p_good_to_bad / total if total > 0 else 0.0  # stuck in Good (start state)
        return (1.0 - pi_bad) * self.loss_good + pi_bad * self.loss_bad


@dataclass(frozen=True)
class LinkStats:
    """Counters of a Link (a snapshot).  sent + duplicated == delivered + lost + dropped_outage + in_flight."""

    sent: int = 0
    delivered: int = 0
    lost: int = 0
    duplicated: int = 0
    dropped_outage: int = 0
    in_flight: int = 0

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class Link:
    """One direction of a simulated link: ``send`` payloads, ``poll`` the ones that are due.

    ``config`` is a LinkConfig or a dict for LinkConfig.from_dict; ``stream``
    selects an independent random stream for the same seed.  Time arguments
    are integer nanoseconds and must never decrease across calls (ValueError).
    Payloads are opaque and never copied or compared.
    """

    def __init__(self, config: LinkConfig | Mapping[str, Any], stream: int = 0):
        if not isinstance(config, LinkConfig):
            config = LinkConfig.from_dict(config)
        self._cfg = config
        if isinstance(stream, bool) or not isinstance(stream, numbers.Integral) or stream < 0:
            raise ValueError(f'stream must be a non-negative integer, got {stream!r}')
        ss = np.random.SeedSequence(config.seed, spawn_key=(int(stream),))
        self._rng_loss, self._rng_delay, self._rng_jitter, self._rng_dup = (
            np.random.default_rng(s) for s in ss.spawn(4))
        self._delay_ns = _s_to_ns(config.delay_s)
        self._delay_max_ns = _s_to_ns(config.delay_max_s)
        self._jitter_ns = config.jitter_s * _NS_PER_S
        self._outages_ns = [(_s_to_ns(a), _s_to_ns(b)) for a, b in config.outages]
        self._bad = False  # Gilbert-Elliott state, starts Good
        self._heap: list[tuple[int, int, Any]] = []  # (due_ns, schedule order, payload)
        self._order = 0
        self._last_due = -2**63  # for FIFO
        self._now = None
        self._sent = self._delivered = self._lost = self._duplicated = self._dropped_outage = 0

    @property
    def config(self) -> LinkConfig:
        return self._cfg

    @property
    def now_ns(self) -> int | None:
        """The newest sim time the link was given (by send or poll); None before the first."""
        return self._now

    @property
    def stats(self) -> LinkStats:
        return LinkStats(self._sent, self._delivered, self._lost, self._duplicated,
                         self._dropped_outage, len(self._heap))

    def _advance(self, now_ns) -> int:
        if isinstance(now_ns, bool):
            raise TypeError('now_ns must be an integer number of nanoseconds, not bool')
        try:
            now = operator.index(now_ns)
        except TypeError:
            raise TypeError(f'now_ns must be an integer number of nanoseconds, '
                            f'got {type(now_ns).__name__}') from None
        if self._now is not None and now < self._now:
            raise ValueError(f'time went backwards: {now} ns after {self._now} ns')
        self._now = now
        return now

    def _in_outage(self, now: int) -> bool:
        return any(start <= now < end for start, end in self._outages_ns)

    def _is_lost(self) -> bool:
        cfg = self._cfg
        if cfg.loss_model == 'none':
            return False
        if cfg.loss_model == 'bernoulli':
            return bool(self._rng_loss.random() < cfg.loss_p)
        rng = self._rng_loss
        lost = bool(rng.random() < (cfg.loss_bad if self._bad else cfg.loss_good))
        if self._bad:
            self._bad = not (rng.random() < cfg.p_bad_to_good)
        else:
            self._bad = bool(rng.random() < cfg.p_good_to_bad)
        return lost

    def _draw_delay_ns(self) -> int:
        d = self._delay_ns
        if self._delay_max_ns > d:
            d = int(self._rng_delay.integers(d, self._delay_max_ns, endpoint=True))
        if self._jitter_ns > 0:
            d += int(round(self._rng_jitter.normal(0.0, self._jitter_ns)))
        return max(d, 0)

    def _schedule(self, now: int, payload) -> None:
        due = now + self._draw_delay_ns()
        if not self._cfg.reorder:
            due = max(due, self._last_due)
            self._last_due = due
        heapq.heappush(self._heap, (due, self._order, payload))
        self._order += 1

    def send(self, now_ns: int, payload) -> None:
        """Offer ``payload`` to the link at sim time ``now_ns``; it may be dropped, lost or duplicated."""
        now = self._advance(now_ns)
        self._sent += 1
        if self._in_outage(now):
            self._dropped_outage += 1
            return
        if self._is_lost():
            self._lost += 1
            return
        self._schedule(now, payload)
        if self._cfg.duplicate_p > 0.0 and self._rng_dup.random() < self._cfg.duplicate_p:
            self._duplicated += 1
            self._schedule(now, payload)

    def poll(self, now_ns: int) -> list:
        """Remove and return every payload due at or before ``now_ns`` (delivery order, ties in send order)."""
        now = self._advance(now_ns)
        out = []
        heap = self._heap
        while heap and heap[0][0] <= now:
            out.append(heapq.heappop(heap)[2])
        self._delivered += len(out)
        return out

    def in_flight(self) -> list:
        """Payloads scheduled but not yet delivered, in the order they will be delivered."""
        return [p for _, _, p in sorted(self._heap, key=lambda e: (e[0], e[1]))]

    def next_due_ns(self) -> int | None:
        """Delivery time of the next payload, or None if nothing is in flight."""
        return self._heap[0][0] if self._heap else None
