"""The energy balance of summary.json (analysis.passivity) whatever the order in which the two
tanks sample, and still catching energy that is really created.

The recording in passivity_out_of_step.json is a window of a real-time run with one process
per node (its ``source``): there the slave tank serves an older tick after energy the master
sent at a later stamp has reached it, so at equal stamps it has received more than the master
had sent. Each tank's own books are exact and the two directions close the balance; only a
comparison at equal stamps would call the lead created energy.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from coop_teleop_bringup import analysis
from coop_teleop_bringup.runner import run
from coop_teleop_msgs import topics

F = analysis.F
RECORDED = json.loads((Path(__file__).parent / 'passivity_out_of_step.json').read_text())


def recorded():
    """(master tank, slave tank, master packets, slave packets) of the out-of-step recording."""
    return (np.array(RECORDED['master_tank']), np.array(RECORDED['slave_tank']),
            np.array(RECORDED['master_packets'], dtype=np.int64),
            np.array(RECORDED['slave_packets'], dtype=np.int64))


def own_balance_error(tank):
    return tank[:, F['level_J']] - (tank[:, F['initial_J']] + tank[:, F['harvested_J']] + tank[:, F['received_J']]
                                    + tank[:, F['reclaimed_J']] - tank[:, F['sent_J']] - tank[:, F['metered_J']])


def slave_lead(m, s):
    """Per aligned stamp, how much more the slave had received than the master had sent (> 0: ahead)."""
    am, as_ = analysis._aligned(m, s)
    return as_[:, F['received_J']] + am[:, F['reclaimed_J']] - am[:, F['sent_J']]


def test_the_recording_is_out_of_step_and_creates_nothing():
    m, s, mp, sp = recorded()
    assert list(RECORDED['fields']) == list(topics.TANK_FIELDS)
    # what the check must not take for created energy: the slave ahead of the master's stamp ...
    assert slave_lead(m, s).max() > 1e-4
    # ... while each tank's books are exact and the two directions, unclipped, close the balance
    for tank in (m, s):
        assert np.abs(own_balance_error(tank)).max() < 1e-15
    am, as_ = analysis._aligned(m, s)
    net = sum(a[:, F['level_J']] + a[:, F['metered_J']] - a[:, F['initial_J']] - a[:, F['harvested_J']]
              for a in (am, as_))
    flows = sum(b[:, F['received_J']] + a[:, F['reclaimed_J']] - a[:, F['sent_J']] for a, b in ((am, as_), (as_, am)))
    assert np.abs(net - flows).max() < 1e-15
    # at equal stamps alone the lead reads as created energy; with the packets it does not
    assert analysis.passivity(m, s)['max_created_J'] > 1e-4
    assert analysis.passivity(m, s, mp, sp)['max_created_J'] <= 1e-15


def test_in_step_samples_give_the_stamp_aligned_figures_bit_for_bit(tmp_path):
    """A lockstep run: every figure of the summary (computed with the packets) equals the
    comparison at equal stamps alone, to the bit."""
    summary = run('onedof_case2', tmp_path, ['duration_s=0.3'], progress=False, plots=False, bag=False,
                  snapshots=False)
    m = np.loadtxt(tmp_path / 'timeseries' / 'tank_master.csv', delimiter=',', skiprows=1, ndmin=2)
    s = np.loadtxt(tmp_path / 'timeseries' / 'tank_slave.csv', delimiter=',', skiprows=1, ndmin=2)
    assert summary['passivity']['energy_sent_J']['master'] > 0.0     # packets were exchanged
    assert json.dumps(summary['passivity']) == json.dumps(analysis.passivity(m, s))


def credit_extra(tank, from_stamp, extra_J):
    """The tank's telemetry as if it had credited extra_J more from from_stamp on (its own books
    stay exact: received and level both higher)."""
    out = tank.copy()
    later = out[:, 0] >= from_stamp
    out[later, F['received_J']] += extra_J
    out[later, F['level_J']] += extra_J
    return out


@pytest.mark.parametrize('extra_J', [1e-6, 1e-3])
def test_energy_credited_beyond_what_was_sent_is_caught_out_of_step(extra_J):
    """The slave credits more than the master sent (a forged or duplicated packet accepted):
    caught although the slave is ahead of the stamps, whatever the size."""
    m, s, mp, sp = recorded()
    edited = credit_extra(s, s[len(s) // 2, 0], extra_J)
    created = analysis.passivity(m, edited, mp, sp)['max_created_J']
    assert created == pytest.approx(extra_J, rel=1e-6)


def test_an_acknowledged_packet_the_sender_never_sent_is_not_taken_as_a_lead():
    """A receiver that acknowledges a sequence number the sender never used has accepted a
    packet the sender did not send: its lead is not excused by the packets, so what it
    received beyond the sender's sent energy at equal stamps is created energy."""
    m, s, mp, sp = recorded()
    forged = sp.copy()
    forged[:, 2] = np.where(forged[:, 2] >= 0, mp[:, 1].max() + 1000, -1)
    assert analysis.passivity(m, s, mp, forged)['max_created_J'] == \
        pytest.approx(analysis.passivity(m, s)['max_created_J'], rel=1e-12)


def test_a_tank_that_spends_below_zero_or_books_more_than_it_had_is_caught():
    m, s, mp, sp = recorded()
    k = int(np.flatnonzero(np.isin(s[:, 0], m[:, 0]))[3])          # a slave sample with a master one
    below = s.copy()
    below[k, F['metered_J']] += below[k, F['level_J']] + 2e-4       # spent its level and 0.2 mJ more
    below[k, F['level_J']] = -2e-4
    assert np.abs(own_balance_error(below)).max() < 1e-15
    assert analysis.passivity(m, below, mp, sp)['max_created_J'] == pytest.approx(2e-4, rel=1e-9)
    books = m.copy()
    books[5:, F['level_J']] += 3e-4                                 # a level its flows do not explain
    assert analysis.passivity(books, s, mp, sp)['max_created_J'] == pytest.approx(3e-4, rel=1e-6)


def test_without_packets_of_a_direction_the_samples_are_taken_to_be_in_step():
    m, s, mp, sp = recorded()
    empty = np.zeros((0, 3), dtype=np.int64)
    stamp_aligned = analysis.passivity(m, s)
    assert analysis.passivity(m, s, empty, empty) == stamp_aligned
    assert analysis.passivity(m, s, mp, empty) == stamp_aligned


def test_sent_packets_reads_the_header_of_keyed_and_unkeyed_packets():
    from std_msgs.msg import UInt8MultiArray
    from coop_teleop_msgs.energy_codec import Ack, EnergySender

    def msg(data):
        return 0, UInt8MultiArray(data=list(data))
    keyed, plain = EnergySender(1, key=b'k', first_seq=7), EnergySender(2)
    rows = [msg(keyed.pack(0.5, 1000)), msg(plain.pack(0.25, 2000, Ack(3, 4, 0.1))), msg(b'not a packet')]
    assert analysis.sent_packets(rows).tolist() == [[1000, 7, -1], [2000, 0, 4]]
    assert analysis.sent_packets([]).shape == (0, 3)
