"""Energy lost in the channel goes back to its sender, and nothing is ever created.

The acknowledgement protocol of coop_teleop_msgs.energy_codec (version 2): every
packet may say "of your packets L..H I accepted R J and will accept no other <= H";
the sender books the rest of L..H back. These tests drive real senders, receivers,
tank ports and seeded link models (the relay's own) with loss, duplication and
reordering, and check the balance at every step.
"""

import numpy as np
import pytest

from coop_teleop_channel.link import Link, LinkConfig
from coop_teleop_channel.tank import TankConfig
from coop_teleop_channel.tank_port import TankPort
from coop_teleop_msgs import energy_codec as ec
from coop_teleop_msgs.energy_codec import Ack, EnergyPacketError, EnergyReceiver, EnergySender, decode

BAD = dict(delay_s=0.02, delay_max_s=0.2, reorder=True, duplicate_p=0.1, loss_model='gilbert_elliott',
           p_good_to_bad=0.0125, p_bad_to_good=0.05, loss_good=0.0, loss_bad=1.0)


def test_receiver_refuses_what_it_acknowledged():
    s, r = EnergySender(1), EnergyReceiver()
    data = [s.pack(1.0, i) for i in range(6)]
    for i in (0, 2, 5):
        r.accept(data[i])
    a = r.ack(1)
    assert (a.first_seq, a.seq, a.energy_j) == (0, 5, 3.0)
    for i in (1, 3, 4):                                   # inside the window, but acknowledged: refused
        with pytest.raises(EnergyPacketError) as info:
            r.accept(data[i])
        assert info.value.reason == ec.STALE
    assert r.accepted_energy_j == 3.0
    assert s.process_ack(a) == pytest.approx(3.0)        # 1, 3 and 4 were lost: 3 J back
    assert s.process_ack(a) == 0.0                        # the same acknowledgement again: nothing
    assert r.ack(2) is None                               # nothing from sender 2 yet


def test_sender_ignores_acknowledgements_it_cannot_vouch_for():
    s = EnergySender(1, first_seq=100)
    for i in range(10):
        s.pack(0.5, i)                                    # seqs 100..109
    assert s.process_ack(Ack(100, 110, 0.0)) == 0.0       # a number never sent
    assert s.process_ack(Ack(0, 50, 0.0)) == 0.0          # older than this sender
    assert s.process_ack(Ack(100, 104, 1.0)) == pytest.approx(1.5)
    assert s.process_ack(Ack(100, 103, 0.0)) == 0.0       # an older (reordered) acknowledgement
    assert s.process_ack(Ack(100, 106, 1.0)) == pytest.approx(1.0)   # 105, 106 lost as well
    assert s.process_ack(Ack(90, 108, 0.0)) == 0.0        # an older epoch
    assert s.reclaimed_energy_j == pytest.approx(2.5)
    with pytest.raises(TypeError):
        s.process_ack((100, 104, 1.0))


def test_a_restarted_sender_never_books_back_what_its_predecessor_delivered():
    """Epoch from the first instance: R counts its packets too, so the new one gets back less, not more."""
    r = EnergyReceiver(window=64)
    old = EnergySender(1, first_seq=1000)
    for i in range(20):
        r.accept(old.pack(1.0, i))                        # 20 J delivered by the first instance
    new = EnergySender(1, first_seq=1030)                 # restarts less than a window above
    pk = [new.pack(1.0, i) for i in range(10)]
    for p in pk[::2]:
        r.accept(p)                                       # 5 of its 10 J arrive
    back = new.process_ack(r.ack(1))
    assert 0.0 <= back <= 5.0 + 1e-12                     # at most what it really lost (here: nothing)
    far = EnergySender(1, first_seq=10_000)               # a jump of more than a window: a new epoch
    pk = [far.pack(1.0, i) for i in range(10)]
    for p in pk[:7]:
        r.accept(p)
    assert far.process_ack(r.ack(1)) == pytest.approx(0.0, abs=1e-9)   # 7 of 7 acknowledged ones arrived
    for p in pk[7:]:
        r.accept(p)
    assert far.process_ack(r.ack(1)) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_a_bad_link_never_creates_energy_and_loses_only_what_is_in_flight(seed):
    """Sender -> link (20 % bursty loss, 10 % duplicates, 20-200 ms reordering) -> receiver; the
    acknowledgements come back over a second bad link. At every tick received + booked back <= sent;
    once the traffic (0 J packets at the end, as the tanks' heartbeats) has carried acknowledgements
    past the last energy packet and the link fell quiet, all that was sent is accounted for except
    the packets numbered below the first one the receiver accepted (L of its epoch): those the
    protocol never books back (it cannot know whether they will still arrive)."""
    fwd = Link(LinkConfig(seed=seed, **BAD))
    back = Link(LinkConfig(seed=seed + 100, **BAD))
    s, r = EnergySender(1, first_seq=7), EnergyReceiver()
    rng = np.random.default_rng(seed)
    booked = 0.0
    energy = {}
    dt = 1_000_000
    for k in range(30_000):
        t = k * dt
        if k < 27_000 and k % 10 == 0:                    # energy, then 0 J packets (as heartbeats)
            energy[s.next_seq] = float(rng.uniform(0.0, 0.05)) if k < 20_000 else 0.0
            fwd.send(t, s.pack(energy[s.next_seq], t))
        for data in fwd.poll(t):
            try:
                r.accept(data)
            except EnergyPacketError as exc:
                assert exc.reason in (ec.REPLAYED, ec.STALE)
        if k % 10 == 5 and r.accepted_count:
            back.send(t, r.ack(1))
        for a in back.poll(t):
            booked += s.process_ack(a)
        assert r.accepted_energy_j + booked <= s.sent_energy_j + 1e-12
    assert fwd.stats.as_dict()['lost'] > 100
    assert booked > 0.1 * s.sent_energy_j
    first = r.ack(1).first_seq
    below = sum(e for seq, e in energy.items() if seq < first)
    assert s.sent_energy_j - (r.accepted_energy_j + booked) == pytest.approx(below, abs=1e-9)
    assert below < 0.01 * s.sent_energy_j


def test_two_tank_ports_keep_their_energy_over_a_lossy_link():
    """SETP between two idle tanks (no metering) over 20 % bursty loss: without acknowledgements each
    lost packet takes beta E away and both tanks drain; with them the total stays (levels plus what
    is in flight) and never rises above the initial energy."""
    cfg = dict(desired_J=1.0, beta=0.01, exchange_every=10, peer_timeout_s=0.25)
    a, b = TankPort(TankConfig(initial_J=5.0, **cfg), 1, 2), TankPort(TankConfig(initial_J=2.0, **cfg), 2, 1)
    ab, ba = Link(LinkConfig(seed=5, **BAD)), Link(LinkConfig(seed=6, **BAD))
    dt = 1_000_000
    for k in range(20_000):                               # 20 s
        t = k * dt
        for data in ab.poll(t):
            try:
                b.receive(data)
            except EnergyPacketError:
                pass
        for data in ba.poll(t):
            try:
                a.receive(data)
            except EnergyPacketError:
                pass
        for port, link in ((a, ab), (b, ba)):
            packet = port.tick(t, 0.0)
            if packet is not None:
                link.send(t, packet)
        total = a.tank.level + b.tank.level
        assert total <= 7.0 + 1e-9
        if k == 10_000:
            half_time = total
        for port in (a, b):
            assert abs(port.tank.balance_error()) < 1e-9
    lost = ab.stats.as_dict()['lost'] + ba.stats.as_dict()['lost']
    assert lost > 100
    # Without acknowledgements 20 % of beta E per exchange would be gone: 7 J e^(-0.2 * 0.01 * 100 * 20)
    # = 0.13 J left. With them only what is in flight or waiting for its acknowledgement is out of the
    # tanks (~2 mean delays of SETP, ~0.9 J here), and that does not grow:
    assert total > 7.0 * 0.8
    assert abs(total - half_time) < 0.05 * 7.0
    assert abs(a.tank.level - b.tank.level) < 1.0         # and SETP still equalises (3 J apart at t = 0)
    assert a.tank.ledger.reclaimed > 0.0 and b.tank.ledger.reclaimed > 0.0
    assert decode(a.tick(20_000 * dt, 0.0)).ack is not None


def test_a_restarted_tank_starts_empty_and_is_filled_by_its_peer():
    """A node that joins a running loop must not bring the scenario's initial energy in again."""
    cfg = dict(desired_J=1.0, beta=0.01, exchange_every=1)
    peer = TankPort(TankConfig(initial_J=2.0, **cfg), 1, 2)
    late = TankPort(TankConfig(initial_J=2.0, **cfg), 2, 1)
    late.start_empty()
    assert late.tank.level == 0.0 and late.tank.balance_error() == 0.0
    for k in range(3000):
        for src, dst in ((peer, late), (late, peer)):
            packet = src.tick(k * 1_000_000, 0.0)
            if packet is not None:
                dst.receive(packet)
    assert peer.tank.level + late.tank.level == pytest.approx(2.0, abs=0.05)   # the 2 J, now shared
    assert late.tank.level > 0.8
    with pytest.raises(RuntimeError):
        late.start_empty()
