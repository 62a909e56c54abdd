"""Tests of coop_teleop_channel.link: exact sim-time delays, loss, duplication, order, outages.

Statistical checks use 4-sigma bounds, so with the fixed seeds they are
deterministic, and a wrong model (wrong rate, no burstiness, ...) falls far
outside them.
"""

import math

import numpy as np
import pytest

from coop_teleop_channel.link import Link, LinkConfig, LinkStats

MS = 1_000_000  # ns


def run_ticks(link, n_ticks, dt_ns=MS, send_every=1, t0=0):
    """Send the send time as payload every `send_every` ticks and poll every tick.

    Returns a list of (send_ns, delivery_ns) in delivery order.
    """
    out = []
    for k in range(n_ticks):
        now = t0 + k * dt_ns
        if k % send_every == 0:
            link.send(now, now)
        out.extend((p, now) for p in link.poll(now))
    return out


def run_exact(link, n, period_ns=MS):
    """Send payload = send time every period_ns, n times; poll at every exact due time.

    Returns (send_ns, delivery_ns) in delivery order, with no tick quantisation.
    """
    out = []

    def drain(until):
        while (t := link.next_due_ns()) is not None and t <= until:
            got = link.poll(t)
            assert got, f'next_due_ns() said {t} but poll({t}) delivered nothing'
            out.extend((p, t) for p in got)

    for k in range(n):
        drain(k * period_ns)
        link.send(k * period_ns, k * period_ns)
    drain(2**62)
    return out


def four_sigma(n, p):
    return 4.0 * math.sqrt(n * p * (1.0 - p))


# --- exact constant delay -------------------------------------------------------------

@pytest.mark.parametrize('delay_s', [0.05, 0.2])
def test_constant_delay_is_exact_in_sim_time(delay_s):
    d_ns = {0.05: 50 * MS, 0.2: 200 * MS}[delay_s]
    link = Link(LinkConfig(delay_s=delay_s))
    sends = {3 * MS, 4 * MS, 17 * MS}  # a few packets, sent on 1 ms ticks
    seen = {}
    for k in range(400):
        now = k * MS
        if now in sends:
            link.send(now, now)
        for p in link.poll(now):
            seen[p] = now
    assert seen == {t: t + d_ns for t in sends}  # not a tick early, not a tick late


def test_constant_delay_every_tick_and_off_grid_poll():
    link = Link(LinkConfig(delay_s=0.05))
    res = run_ticks(link, 1000)
    assert len(res) == 1000 - 50 and all(r - s == 50 * MS for s, r in res)
    link2 = Link(LinkConfig(delay_s=0.05))
    link2.send(0, 'a')
    assert link2.poll(50 * MS - 1) == [] and link2.poll(50 * MS) == ['a']


def test_zero_delay_is_delivered_in_the_same_tick():
    link = Link(LinkConfig())
    link.send(5, 'x')
    assert link.poll(5) == ['x']


def test_ties_are_delivered_in_send_order():
    link = Link(LinkConfig(delay_s=0.01, reorder=True))
    for i in range(5):
        link.send(0, i)
    assert link.in_flight() == [0, 1, 2, 3, 4]
    assert link.poll(10 * MS) == [0, 1, 2, 3, 4]


# --- variable delay, jitter, order ---------------------------------------------------------

def test_variable_delay_within_bounds_and_uniform():
    lo, hi, n = 20 * MS, 80 * MS, 5000
    link = Link(LinkConfig(delay_s=0.02, delay_max_s=0.08, reorder=True, seed=3))
    delays = np.array([r - s for s, r in run_exact(link, n)])
    assert len(delays) == n
    assert delays.min() >= lo and delays.max() <= hi
    # spread over the whole interval, uniformly: mean and std of U(lo, hi)
    assert delays.min() < lo + MS and delays.max() > hi - MS
    sd = (hi - lo) / math.sqrt(12)
    assert abs(delays.mean() - (lo + hi) / 2) < 4 * sd / math.sqrt(n)
    assert abs(delays.std() - sd) < 0.05 * sd


def test_variable_delay_includes_both_ends():
    """[delay_s, delay_max_s] is closed: on a 3-value range every value, ends included, occurs."""
    link = Link(LinkConfig(delay_s=10e-9, delay_max_s=12e-9, reorder=True, seed=1))
    delays = [r - s for s, r in run_exact(link, 300)]
    assert sorted(set(delays)) == [10, 11, 12]


def test_fifo_is_preserved_without_reorder():
    cfg = dict(delay_s=0.0, delay_max_s=0.1, seed=5)
    fifo = run_exact(Link(dict(cfg, reorder=False)), 3000)
    order = [s for s, _ in fifo]
    assert order == sorted(order) and len(order) == 3000
    # Same seed, same delay draws: the FIFO delivery time is exactly the running max of the
    # due times the reordering link uses (head-of-line blocking, never earlier than own due).
    free = dict((s, r) for s, r in run_exact(Link(dict(cfg, reorder=True)), 3000))
    expected = np.maximum.accumulate([free[s] for s in order])
    assert [r for _, r in fifo] == expected.tolist()
    assert sum(r != free[s] for s, r in fifo) > 100  # FIFO really had to hold packets back


def test_reordering_happens_with_reorder_and_wide_variable_delay():
    link = Link(LinkConfig(delay_s=0.0, delay_max_s=0.1, reorder=True, seed=5))
    order = [s for s, _ in run_exact(link, 3000)]
    inversions = sum(a > b for a, b in zip(order, order[1:]))
    assert inversions > 0.3 * len(order)  # delay spread 100x the send period: heavy reordering
    assert sorted(order) == list(range(0, 3000 * MS, MS))  # nothing lost or invented


def test_jitter_is_zero_mean_gaussian_and_never_negative():
    n = 5000
    link = Link(LinkConfig(delay_s=0.05, jitter_s=0.005, reorder=True, seed=11))
    delays = np.array([r - s for s, r in run_exact(link, n)]) / 1e9
    assert abs(delays.mean() - 0.05) < 4 * 0.005 / math.sqrt(n)
    assert abs(delays.std() - 0.005) < 0.05 * 0.005
    link = Link(LinkConfig(delay_s=0.001, jitter_s=0.01, reorder=True, seed=11))
    delays = np.array([r - s for s, r in run_exact(link, 2000)])
    assert delays.min() == 0  # clipped at zero, and clipping does happen here


# --- loss and duplication -------------------------------------------------------------------

def test_bernoulli_loss_rate():
    n, p = 20_000, 0.1
    link = Link(LinkConfig(delay_s=0.001, loss_model='bernoulli', loss_p=p, seed=1))
    res = run_ticks(link, n + 2)
    st = link.stats
    assert st.sent == n + 2 and abs(st.lost - (n + 2) * p) < four_sigma(n + 2, p)
    assert st.delivered == len(res) == st.sent - st.lost - st.in_flight
    # losses are independent: a loss tells nothing about the next packet
    lost = np.ones(n + 2, bool)
    lost[[s // MS for s, _ in res] + [s // MS for s in link.in_flight()]] = False
    both = np.sum(lost[1:] & lost[:-1])
    assert abs(both - (n + 1) * p * p) < four_sigma(n + 1, p * p)


def test_duplication_rate_and_copies_get_their_own_delay():
    n, p = 20_000, 0.05
    link = Link(LinkConfig(delay_s=0.01, delay_max_s=0.03, duplicate_p=p, reorder=True, seed=2))
    res = run_exact(link, n)
    st = link.stats
    assert abs(st.duplicated - n * p) < four_sigma(n, p)
    assert st.delivered == len(res) == n + st.duplicated and st.lost == 0
    by_payload = {}
    for s, r in res:
        by_payload.setdefault(s, []).append(r)
    dup_times = [v for v in by_payload.values() if len(v) == 2]
    assert len(dup_times) == st.duplicated and max(map(len, by_payload.values())) == 2
    assert sum(a != b for a, b in dup_times) > 0.9 * len(dup_times)  # independent delay draws


def test_loss_is_not_duplicated_and_accounting_balances():
    link = Link(LinkConfig(delay_s=0.002, delay_max_s=0.02, loss_model='bernoulli', loss_p=0.2,
                           duplicate_p=0.3, outages=[[0.1, 0.2]], seed=9))
    for k in range(1000):
        link.send(k * MS, k)
        link.poll(k * MS)
        s = link.stats
        assert s.sent + s.duplicated == s.delivered + s.lost + s.dropped_outage + s.in_flight
        assert s.in_flight == len(link.in_flight())
    assert isinstance(link.stats, LinkStats) and link.stats.as_dict()['sent'] == 1000


def burst_lengths(lost):
    lengths, run = [], 0
    for x in lost:
        if x:
            run += 1
        elif run:
            lengths.append(run)
            run = 0
    if run:
        lengths.append(run)
    return np.array(lengths)


def test_gilbert_elliott_loss_is_bursty_with_the_right_rates():
    n, p_gb, p_bg = 100_000, 0.02, 0.25
    cfg = LinkConfig(loss_model='gilbert_elliott', p_good_to_bad=p_gb, p_bad_to_good=p_bg, seed=4)
    link = Link(cfg)
    lost = np.zeros(n, bool)
    for k in range(n):
        link.send(k, k)
        lost[k] = not link.poll(k)
    # mean burst length 1/p_bg (geometric: sd sqrt(1-p)/p)
    bursts = burst_lengths(lost)
    mean_burst, sd_burst = 1 / p_bg, math.sqrt(1 - p_bg) / p_bg
    assert abs(bursts.mean() - mean_burst) < 4 * sd_burst / math.sqrt(len(bursts))
    # long-run loss = stationary P(bad); Markov-correlated, so the variance is inflated
    pi = p_gb / (p_gb + p_bg)
    lam = 1 - p_gb - p_bg
    sd_rate = math.sqrt(pi * (1 - pi) * (1 + lam) / (1 - lam) / n)
    assert abs(lost.mean() - pi) < 4 * sd_rate
    assert cfg.expected_loss_rate() == pytest.approx(pi)
    # and bursty: a Bernoulli process with the same rate would have bursts of ~1.08
    assert bursts.mean() > 3 * (1 / (1 - pi))


def test_gilbert_elliott_with_partial_loss_in_each_state():
    n, p_gb, p_bg, l_g, l_b = 100_000, 0.05, 0.2, 0.01, 0.6
    cfg = LinkConfig(loss_model='gilbert_elliott', p_good_to_bad=p_gb, p_bad_to_good=p_bg,
                     loss_good=l_g, loss_bad=l_b, seed=8)
    link = Link(cfg)
    for k in range(n):
        link.send(k, k)
    pi = p_gb / (p_gb + p_bg)
    rate = (1 - pi) * l_g + pi * l_b
    lam = 1 - p_gb - p_bg
    var = rate * (1 - rate) + (l_b - l_g) ** 2 * pi * (1 - pi) * 2 * lam / (1 - lam)
    assert abs(link.stats.lost / n - rate) < 4 * math.sqrt(var / n)
    assert cfg.expected_loss_rate() == pytest.approx(rate)


# --- outages ---------------------------------------------------------------------------

def test_outages_drop_everything_inside_and_nothing_outside():
    cfg = LinkConfig(delay_s=0.01, outages=[[1.0, 1.5], [3.0, 3.2]])
    link = Link(cfg)
    res = run_ticks(link, 5000)
    res += [(s, None) for s in link.in_flight()]
    got = {s for s, _ in res}
    for k in range(5000):
        t = k * MS
        inside = 1000 * MS <= t < 1500 * MS or 3000 * MS <= t < 3200 * MS
        assert (t not in got) == inside, t
    assert link.stats.dropped_outage == 500 + 200
    assert 1000 * MS - MS in got and 1500 * MS in got  # boundaries: start inclusive, end exclusive


def test_packets_in_flight_when_an_outage_starts_are_delivered():
    link = Link(LinkConfig(delay_s=0.2, outages=[[0.1, 0.5]]))
    link.send(90 * MS, 'before')
    link.send(100 * MS, 'during')
    assert link.poll(290 * MS) == ['before'] and link.poll(10**9) == []
    assert link.stats.dropped_outage == 1


# --- determinism ---------------------------------------------------------------------------

NOISY = dict(delay_s=0.01, delay_max_s=0.05, jitter_s=0.002, loss_model='gilbert_elliott',
             p_good_to_bad=0.05, p_bad_to_good=0.3, loss_good=0.02, duplicate_p=0.1, reorder=True)


def trace(link, n=3000):
    return run_ticks(link, n) + [(s, None) for s in link.in_flight()]


def test_same_seed_same_output():
    a, b = trace(Link(dict(NOISY, seed=42))), trace(Link(LinkConfig(**NOISY, seed=42)))
    assert a == b and len(a) > 2000


def test_different_seed_or_stream_gives_a_different_output():
    base = trace(Link(dict(NOISY, seed=42)))
    assert trace(Link(dict(NOISY, seed=43))) != base
    assert trace(Link(dict(NOISY, seed=42), stream=1)) != base


def test_random_streams_are_separate_per_purpose():
    """Changing duplication must not change which packets are lost."""
    def lost_set(dup):
        link = Link(dict(NOISY, duplicate_p=dup, seed=7))
        got = {s for s, _ in trace(link)}
        return {k * MS for k in range(3000)} - got
    assert lost_set(0.0) == lost_set(0.4) != set()


# --- time and configuration validation -------------------------------------------------------

def test_time_must_be_integer_and_monotonic():
    link = Link(LinkConfig(delay_s=0.01))
    link.send(np.int64(10), 'a')  # numpy integers are fine
    with pytest.raises(TypeError, match='integer'):
        link.send(0.5, 'b')
    with pytest.raises(ValueError, match='backwards'):
        link.poll(9)
    assert link.stats.sent == 1


@pytest.mark.parametrize('d, match', [
    (dict(delay=0.1), r"unknown link configuration key\(s\) \['delay'\]"),
    (dict(delay_s=0.1, jiter_s=0.1, los_p=1), r"\['jiter_s', 'los_p'\]"),
    (dict(delay_s=-0.1), r'delay_s: must be >= 0, got -0\.1'),
    (dict(delay_s=0.1, delay_max_s=0.05), r'delay_max_s=0\.05 is below delay_s=0\.1'),
    (dict(jitter_s=-1), r'jitter_s'),
    (dict(delay_s=math.nan), r'delay_s: must be finite'),
    (dict(delay_s='50ms'), r'delay_s: expected a number'),
    (dict(delay_s=True), r'delay_s: expected a number'),
    (dict(loss_model='bernoulli', loss_p=1.5), r'loss_p: must be <= 1, got 1\.5'),
    (dict(duplicate_p=-0.1), r'duplicate_p: must be >= 0, got -0\.1'),
    (dict(loss_model='gilbert_elliott', p_bad_to_good=2), r'p_bad_to_good'),
    (dict(loss_model='markov'), r"loss_model='markov' is not one of"),
    (dict(loss_p=0.1), r"loss_p=0\.1 has no effect with loss_model='none'.*'bernoulli'"),
    (dict(loss_model='bernoulli', loss_bad=0.5), r"loss_bad=0\.5 has no effect.*'gilbert_elliott'"),
    (dict(reorder='yes'), r'reorder must be true or false'),
    (dict(outages=[[1.0]]), r'outages\[0\] must be a \[start_s, end_s\] pair'),
    (dict(outages=[[0, 1], [2.0, 1.0]]), r'outages\[1\]=\[2\.0, 1\.0\]: end must be after start'),
    (dict(outages=[[-1, 1]]), r'outages\[0\]\[0\]'),
    (dict(outages=5), r'outages must be a list'),
    (dict(seed=-3), r'seed must be a non-negative integer'),
    (dict(seed=1.5), r'seed must be a non-negative integer'),
])
def test_config_validation_errors_are_clear(d, match):
    with pytest.raises(ValueError, match=match):
        LinkConfig.from_dict(d)


def test_config_from_dict_round_trip_and_defaults():
    cfg = LinkConfig.from_dict({'delay_s': 0.05, 'outages': [[1, 2]]})
    assert cfg.delay_max_s == 0.05 and cfg.outages == ((1.0, 2.0),) and cfg.seed == 0
    assert LinkConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match='must be a mapping'):
        LinkConfig.from_dict([('delay_s', 1)])
    with pytest.raises(ValueError, match='stream'):
        Link(cfg, stream=-1)
