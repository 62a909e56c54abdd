"""The real-time plant's deadline schedule and statistics (coop_teleop_sim.realtime), on a clock
the test sets: deterministic, whatever the machine."""

import math

import pytest

from coop_teleop_sim.realtime import (MAX_MISSED_FRACTION, Deadlines, InputAges, LogHistogram, classify,
                                      keeping_up)


class SetClock:
    """A monotonic clock the test moves by hand (seconds)."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def started(period=0.001, **kw):
    clock = SetClock()
    d = Deadlines(period, clock=clock, **kw)
    d.start()
    return d, clock


def test_nothing_is_due_before_the_first_deadline():
    d, clock = started()
    clock.t += 0.0009
    assert d.due() is None
    assert (d.ticks, d.missed, d.passed) == (0, 0, 0)


def test_on_time_ticks_follow_absolute_deadlines_without_drift():
    """Woken 0.3 ms late every time: each tick is for the next deadline, t0 + i·period, and the
    lateness does not add up (no sleep(dt) accumulation)."""
    d, clock = started()
    t0 = clock.t
    for i in range(1, 1001):
        clock.t = t0 + i * 0.001 + 0.0003
        due = d.due()
        assert due.index == i and due.missed == 0
        assert due.late_s == pytest.approx(0.0003, abs=1e-9)
        assert d.due() is None        # served: nothing more until the next deadline
    assert (d.ticks, d.missed, d.passed) == (1000, 0, 1000)
    s = d.summary()
    assert s['period']['p50'] == pytest.approx(0.001, rel=0.011)
    assert s['lateness']['max'] == pytest.approx(0.0003, abs=1e-9)


def test_a_late_tick_skips_to_the_latest_deadline_and_counts_the_missed_ones():
    d, clock = started()
    t0 = clock.t
    clock.t = t0 + 0.001
    assert d.due().index == 1
    clock.t = t0 + 0.0047             # deadlines 2, 3 and 4 have passed
    due = d.due()
    assert (due.index, due.missed) == (4, 2)        # serves 4, 2 and 3 are missed, not made up for
    assert due.late_s == pytest.approx(0.0007, abs=1e-9)
    assert d.due() is None                          # no catching up at a faster rate
    clock.t = t0 + 0.005
    assert d.due().index == 5
    assert (d.ticks, d.missed, d.passed) == (3, 2, 5)
    assert d.summary()['period']['max'] == pytest.approx(0.0037, rel=0.011)
    # with an early tolerance too: not two ticks in one wake-up after a late one
    d, clock = started(early_s=0.0005)
    clock.t += 0.0047
    assert d.due().index == 4
    assert d.due() is None
    assert d.ticks + d.missed == d.passed


def test_a_tick_less_than_a_period_late_misses_nothing():
    d, clock = started()
    clock.t += 0.001 * 1.9            # 0.9 periods after deadline 1, before deadline 2
    due = d.due()
    assert (due.index, due.missed) == (1, 0)
    assert due.late_s == pytest.approx(0.0009, abs=1e-9)


def test_a_wake_up_a_little_early_serves_the_deadline():
    """A timer whose phase is a bit off the schedule's: early by less than early_s, the tick is
    served (for its deadline, no miss); earlier than that, not yet."""
    d, clock = started(early_s=0.0002)
    t0 = clock.t
    clock.t = t0 + 0.001 - 0.0003
    assert d.due() is None
    clock.t = t0 + 0.001 - 0.0001
    due = d.due()
    assert (due.index, due.missed) == (1, 0) and due.late_s == pytest.approx(-0.0001, abs=1e-9)


def test_ticks_and_misses_add_up_to_the_deadlines_passed_under_any_wake_ups():
    """A fixed, irregular sequence of wake-ups: after every tick, ticks + missed = deadlines passed
    = the index of the latest deadline served, and the index never goes back."""
    d, clock = started(period=0.002)
    t0 = clock.t
    gaps = [0.0021, 0.0005, 0.0093, 0.0019, 0.0, 0.0301, 0.002, 0.0011, 0.0042, 0.0007] * 20
    last = 0
    for g in gaps:
        clock.t += g
        due = d.due()
        if due is None:
            continue
        assert due.index > last
        last = due.index
        assert d.ticks + d.missed == d.passed == due.index
        assert due.index == max(last, math.floor((clock.t - t0) / 0.002 + 1e-9))
    assert d.missed > 0 and d.ticks > 0


def test_the_window_reports_the_misses_since_the_previous_call():
    d, clock = started()
    t0 = clock.t
    for i in range(1, 101):
        clock.t = t0 + i * 0.001
        d.due()
    assert d.window() == (100, 0)
    clock.t = t0 + 0.1105             # 10 deadlines passed, 9 missed
    d.due()
    assert d.window() == (10, 9)
    assert not keeping_up(9, 10)
    assert keeping_up(1, 100) and not keeping_up(2, 100)
    assert MAX_MISSED_FRACTION == 0.01


def test_bad_periods_are_refused():
    for p in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError):
            Deadlines(p)
    with pytest.raises(ValueError):
        Deadlines(0.001, early_s=0.001)
    with pytest.raises(RuntimeError):
        Deadlines(0.001).due()


def test_histogram_quantiles_to_one_percent_in_bounded_memory():
    h = LogHistogram()
    bins = len(h.counts)
    for i in range(1, 100001):
        h.add(i * 1e-6)               # 1 us .. 100 ms, uniform
    assert len(h.counts) == bins
    assert h.quantile(0.5) == pytest.approx(0.05, rel=0.011)
    assert h.quantile(0.99) == pytest.approx(0.099, rel=0.011)
    assert h.summary()['max'] == pytest.approx(0.1)
    assert h.summary()['n'] == 100000
    assert LogHistogram().summary() == {'n': 0, 'p50': None, 'p99': None, 'max': None}
    h.add(0.0)                        # below the range: counted in the first bin
    assert h.n == 100001
    with pytest.raises(ValueError):
        h.add(math.nan)


def test_input_ages_count_fresh_reused_and_held_inputs():
    ages = InputAges(['left', 'right'])
    # previous tick at 10.000, this one at 10.001; stale after 50 ms
    assert classify(10.0005, 10.0, 10.001, 0.05) == 'fresh'
    assert classify(9.9995, 10.0, 10.001, 0.05) == 'reused'
    assert classify(9.9, 10.0, 10.001, 0.05) == 'held'
    assert classify(None, 10.0, 10.001, 0.05) == 'held'
    ages.record('left', 'fresh', 0.0005)
    ages.record('left', 'reused', 0.0015)
    ages.record('left', 'held', None)
    s = ages.summary()
    assert {k: s['left'][k] for k in InputAges.KINDS} == {'fresh': 1, 'reused': 1, 'held': 1}
    assert s['left']['age']['n'] == 2 and s['left']['age']['max'] == pytest.approx(0.0015)
    assert s['right']['age']['n'] == 0
    with pytest.raises(ValueError):
        ages.record('left', 'late', 0.1)
