"""Unit tests for coop_teleop_msgs.energy_codec: round trips and every rejection path.

The point of the codec is that the channel can never create energy, so most of
these tests feed it something that must be refused and check that the refusal
is typed, names the right reason, and leaves the accepted totals alone.
"""

import array
import math
import struct
import zlib

import numpy as np
import pytest

from coop_teleop_msgs import energy_codec as ec
from coop_teleop_msgs.energy_codec import (
    EnergyPacket, EnergyPacketError, EnergyReceiver, EnergySender, decode, encode,
)

KEY = b'k' * 32
OTHER_KEY = b'x' * 32


def pkt(sender=7, seq=1, stamp=123_456_789, energy=0.25):
    return EnergyPacket(sender, seq, stamp, energy)


def craft(magic=b'CTEP', version=2, flags=0, reserved=0, sender=7, seq=1,
          stamp=5, energy=0.5, crc=None, key=None, mac=None, ack=(0, 0, 0.0)):
    """Build raw packet bytes field by field, with a correct CRC unless given."""
    header = struct.pack('<4sBBHIQqdQQd', magic, version, flags, reserved, sender, seq, stamp, energy, *ack)
    body = header + struct.pack('<I', zlib.crc32(header) if crc is None else crc)
    if mac is not None:
        body += mac
    elif key is not None:
        import hashlib
        import hmac
        body += hmac.new(key, body, hashlib.sha256).digest()
    return body


def reason_of(data, **kw):
    with pytest.raises(EnergyPacketError) as info:
        decode(data, **kw)
    assert info.value.reason in ec.REASONS
    assert info.value.reason in str(info.value)  # the message names the reason
    return info.value.reason


# --- wire format and round trips -------------------------------------------------

def test_wire_layout_matches_docstring():
    data = encode(pkt(sender=0x01020304, seq=0x1122334455667788, stamp=-3, energy=1.5))
    assert len(data) == ec.PACKET_SIZE == 64
    assert data[:4] == b'CTEP' and data[4] == 2 and data[5] == 0 and data[6:8] == b'\0\0'
    assert data[8:12] == bytes([4, 3, 2, 1])  # little-endian u32
    assert struct.unpack_from('<Q', data, 12)[0] == 0x1122334455667788
    assert struct.unpack_from('<q', data, 20)[0] == -3
    assert struct.unpack_from('<d', data, 28)[0] == 1.5
    assert data[36:60] == bytes(24)          # no acknowledgement: zeros
    assert struct.unpack_from('<I', data, 60)[0] == zlib.crc32(data[:60])
    signed = encode(pkt(), key=KEY)
    assert len(signed) == ec.PACKET_SIZE_HMAC == 96 and signed[5] == ec.FLAG_HMAC
    acked = encode(EnergyPacket(7, 9, 5, 0.0, ec.Ack(3, 8, 0.75)), key=KEY)
    assert acked[5] == ec.FLAG_HMAC | ec.FLAG_ACK
    assert struct.unpack_from('<QQd', acked, 36) == (3, 8, 0.75)


@pytest.mark.parametrize('key', [None, KEY])
def test_round_trip(key):
    for p in [pkt(), pkt(sender=0, seq=0, stamp=0, energy=0.0),
              pkt(sender=2**32 - 1, seq=2**64 - 1, stamp=2**63 - 1, energy=1e3),
              pkt(stamp=-2**63, energy=5e-324)]:
        assert decode(encode(p, key=key), key=key) == p


@pytest.mark.parametrize('convert', [
    bytes, bytearray, memoryview, list, tuple,
    lambda b: array.array('B', b),
    lambda b: array.array('H', list(b)),  # wider items, values still 0..255
    lambda b: np.frombuffer(b, dtype=np.uint8),
    lambda b: [np.uint8(x) for x in b],
])
def test_accepted_input_types(convert):
    data = encode(pkt(energy=2.0), key=KEY)
    assert decode(convert(data), key=KEY).energy_j == 2.0


@pytest.mark.parametrize('bad', [
    None, 3, 1.5, 'CTEP' * 10, object(), {1: 2}, {0, 1},
    [0] * 39 + [256], [0] * 39 + [-1], [0.0] * 40, [True] * 40, [None] * 40,
    np.zeros(40, dtype=np.float64), np.zeros((5, 8), dtype=np.uint8),
    memoryview(array.array('d', [0.0] * 5)), (x for x in range(40)),
])
def test_unsupported_inputs_raise_only_energy_packet_error(bad):
    assert reason_of(bad) == ec.BAD_TYPE


def test_released_memoryview_is_bad_type():
    mv = memoryview(bytearray(encode(pkt())))
    mv.release()
    assert reason_of(mv) == ec.BAD_TYPE


def test_huge_list_is_rejected_without_walking_it():
    assert reason_of([0] * 10_000_000) == ec.BAD_LENGTH


def test_minus_zero_is_normalised():
    p = decode(craft(energy=-0.0))
    assert p.energy_j == 0.0 and math.copysign(1.0, p.energy_j) == 1.0


# --- every rejection path of decode ----------------------------------------------

def test_truncated():
    data = encode(pkt())
    for n in (0, 1, 4, 20, 39, 63):
        assert reason_of(data[:n]) == ec.TRUNCATED
    signed = encode(pkt(), key=KEY)
    for n in (64, 65, 95):
        assert reason_of(signed[:n], key=KEY) == ec.TRUNCATED


def test_too_long():
    assert reason_of(encode(pkt()) + b'\0') == ec.BAD_LENGTH
    assert reason_of(encode(pkt(), key=KEY) + b'\0', key=KEY) == ec.BAD_LENGTH


def test_bad_magic():
    assert reason_of(craft(magic=b'CTEQ')) == ec.BAD_MAGIC
    assert reason_of(b'\0' * 64) == ec.BAD_MAGIC


@pytest.mark.parametrize('version', [0, 1, 3, 255])
def test_bad_version(version):
    assert reason_of(craft(version=version)) == ec.BAD_VERSION


@pytest.mark.parametrize('flags', [0x04, 0x80, 0xFF])
def test_bad_flags(flags):
    assert reason_of(craft(flags=flags)) == ec.BAD_FLAGS


@pytest.mark.parametrize('reserved', [1, 0x8000])
def test_bad_reserved(reserved):
    assert reason_of(craft(reserved=reserved)) == ec.BAD_RESERVED


def test_every_flipped_payload_byte_fails_the_checksum():
    data = encode(pkt())
    for i in range(8, 64):  # fields and CRC; bytes 0..7 have their own checks
        bad = bytearray(data)
        bad[i] ^= 0x10
        assert reason_of(bytes(bad)) == ec.BAD_CHECKSUM, i
    assert reason_of(craft(crc=0)) == ec.BAD_CHECKSUM


def test_hmac_rejections():
    signed = encode(pkt(), key=KEY)
    assert reason_of(signed, key=OTHER_KEY) == ec.BAD_HMAC           # wrong key
    assert reason_of(encode(pkt()), key=KEY) == ec.MISSING_HMAC      # no HMAC, key configured
    assert reason_of(signed) == ec.UNEXPECTED_HMAC                   # HMAC, no key configured
    for i in range(64, 96):                                          # tampered HMAC
        bad = bytearray(signed)
        bad[i] ^= 0x01
        assert reason_of(bytes(bad), key=KEY) == ec.BAD_HMAC, i
    # fields tampered AND the CRC fixed up: only the HMAC can catch that
    forged = craft(flags=ec.FLAG_HMAC, energy=999.0, mac=signed[64:])
    assert reason_of(forged, key=KEY) == ec.BAD_HMAC


@pytest.mark.parametrize('energy', [math.nan, -math.nan, math.inf, -math.inf])
def test_non_finite(energy):
    assert reason_of(craft(energy=energy)) == ec.NON_FINITE
    assert reason_of(craft(energy=energy, flags=ec.FLAG_HMAC, key=KEY), key=KEY) == ec.NON_FINITE


@pytest.mark.parametrize('energy', [-1e-300, -0.5, -1e308])
def test_negative_with_correct_crc_is_still_rejected(energy):
    data = craft(energy=energy)
    assert struct.unpack_from('<I', data, 60)[0] == zlib.crc32(data[:60])  # the CRC is right
    assert reason_of(data) == ec.NEGATIVE
    # even an authenticated sender cannot send negative energy
    assert reason_of(craft(energy=energy, flags=ec.FLAG_HMAC, key=KEY), key=KEY) == ec.NEGATIVE


def test_too_large():
    assert decode(craft(energy=1e3)).energy_j == 1e3   # the limit itself is allowed
    assert reason_of(craft(energy=math.nextafter(1e3, math.inf))) == ec.TOO_LARGE
    assert reason_of(craft(energy=5.0), max_energy_j=4.0) == ec.TOO_LARGE
    assert decode(craft(energy=1e300), max_energy_j=math.inf).energy_j == 1e300


def test_configuration_errors_are_not_packet_errors():
    data = encode(pkt())
    with pytest.raises(TypeError, match='encode the string'):
        decode(data, key='secret')
    with pytest.raises(ValueError, match='empty'):
        decode(data, key=b'')
    with pytest.raises(ValueError, match='max_energy_j'):
        decode(data, max_energy_j=-1.0)
    with pytest.raises(ValueError, match='max_energy_j'):
        decode(data, max_energy_j=math.nan)
    for exc in (TypeError, ValueError):
        try:
            decode(data, key='secret' if exc is TypeError else b'')
        except EnergyPacketError:  # pragma: no cover - would be a bug
            pytest.fail('configuration error reported as a packet error')
        except exc:
            pass


# --- encode / EnergyPacket validation ----------------------------------------------

@pytest.mark.parametrize('kwargs, exc', [
    (dict(energy=math.nan), ValueError), (dict(energy=math.inf), ValueError),
    (dict(energy=-1.0), ValueError), (dict(energy='1.0'), TypeError),
    (dict(sender=-1), ValueError), (dict(sender=2**32), ValueError),
    (dict(seq=-1), ValueError), (dict(seq=2**64), ValueError),
    (dict(stamp=2**63), ValueError), (dict(stamp=-2**63 - 1), ValueError),
    (dict(stamp=1.5), TypeError), (dict(sender=True), TypeError),
])
def test_invalid_packets_cannot_be_built(kwargs, exc):
    with pytest.raises(exc):
        pkt(**kwargs)


def test_encode_revalidates_a_tampered_packet():
    p = pkt()
    object.__setattr__(p, 'energy_j', -1.0)
    with pytest.raises(ValueError, match='negative'):
        encode(p)
    object.__setattr__(p, 'energy_j', math.nan)
    with pytest.raises(ValueError, match='not finite'):
        encode(p)
    with pytest.raises(TypeError):
        encode((7, 1, 2, 0.5))


def test_error_reason_is_checked_and_picklable():
    import pickle
    err = pickle.loads(pickle.dumps(EnergyPacketError(ec.STALE, 'x')))
    assert err.reason == ec.STALE and str(err) == 'STALE: x'
    assert isinstance(err, ValueError)
    with pytest.raises(AssertionError):
        EnergyPacketError('NOT_A_REASON')


# --- EnergySender ------------------------------------------------------------------

def test_sender_sequence_and_totals():
    s = EnergySender(3, key=KEY, first_seq=10)
    packets = [decode(s.pack(e, 1000 + i), key=KEY) for i, e in enumerate([0.1, 0.2, 0.3])]
    assert [p.seq for p in packets] == [10, 11, 12]
    assert [p.stamp_ns for p in packets] == [1000, 1001, 1002]
    assert all(p.sender_id == 3 for p in packets)
    assert s.sent_energy_j == pytest.approx(0.6) and s.sent_count == 3 and s.next_seq == 13


def test_sender_invalid_energy_does_not_consume_a_sequence_number():
    s = EnergySender(3)
    with pytest.raises(ValueError):
        s.pack(-1.0, 0)
    with pytest.raises(ValueError):
        s.pack(math.nan, 0)
    assert s.next_seq == 0 and s.sent_count == 0 and s.sent_energy_j == 0.0
    assert decode(s.pack(1.0, 0)).seq == 0


def test_sender_sequence_exhaustion():
    s = EnergySender(1, first_seq=2**64 - 1)
    s.pack(1.0, 0)
    with pytest.raises(OverflowError):
        s.pack(1.0, 0)


# --- EnergyReceiver: replay window, senders, counters ---------------------------------

def totals(r):
    return (r.accepted_count, r.accepted_energy_j)


def test_receiver_accepts_in_order_stream_and_sums_energy():
    s, r = EnergySender(1, key=KEY), EnergyReceiver(key=KEY)
    for i in range(100):
        r.accept(s.pack(0.01 * i, i))
    assert r.accepted_count == 100 and r.rejected_count == 0
    assert r.accepted_energy_j == pytest.approx(s.sent_energy_j)
    assert sum(r.counters.values()) == 0 and set(r.counters) == ec.REASONS


def test_duplicates_are_rejected_and_do_not_add_energy():
    s, r = EnergySender(1), EnergyReceiver()
    data = s.pack(1.0, 0)
    r.accept(data)
    before = totals(r)
    for _ in range(3):
        with pytest.raises(EnergyPacketError) as info:
            r.accept(data)
        assert info.value.reason == ec.REPLAYED
    assert totals(r) == before == (1, 1.0)
    assert r.counters[ec.REPLAYED] == 3 and r.rejected_count == 3


def test_same_seq_different_content_is_still_a_replay():
    r = EnergyReceiver()
    r.accept(encode(pkt(seq=5, energy=1.0)))
    with pytest.raises(EnergyPacketError) as info:
        r.accept(encode(pkt(seq=5, energy=2.0, stamp=999)))
    assert info.value.reason == ec.REPLAYED and totals(r) == (1, 1.0)


def test_reordered_but_new_packets_are_accepted():
    s, r = EnergySender(1), EnergyReceiver(window=16)
    data = [s.pack(1.0, i) for i in range(20)]
    order = [5, 3, 4, 0, 1, 2, 9, 6, 8, 7, 19, 15, 10, 11, 18, 12, 13, 14, 16, 17]
    for i in order:
        assert r.accept(data[i]).seq == i
    assert totals(r) == (20, 20.0)
    for i in order:  # now each is a replay (inside the window) or stale (behind it)
        with pytest.raises(EnergyPacketError) as info:
            r.accept(data[i])
        assert info.value.reason == (ec.REPLAYED if i > 19 - 16 else ec.STALE), i
    assert totals(r) == (20, 20.0)


def test_stale_packets_outside_the_window():
    s, r = EnergySender(1), EnergyReceiver(window=8)
    data = [s.pack(1.0, i) for i in range(20)]
    r.accept(data[10])
    r.accept(data[3])  # 10 - 3 = 7 < 8: inside the window
    for i in (2, 0):   # 10 - 2 = 8: just outside
        with pytest.raises(EnergyPacketError) as info:
            r.accept(data[i])
        assert info.value.reason == ec.STALE
    r.accept(data[19])  # the window slides: 11 is now 8 behind
    with pytest.raises(EnergyPacketError) as info:
        r.accept(data[11])
    assert info.value.reason == ec.STALE
    r.accept(data[12])
    assert r.counters[ec.STALE] == 3 and totals(r) == (4, 4.0)


def test_replay_after_huge_sequence_jump_is_cheap_and_stale():
    r = EnergyReceiver(window=1024)
    r.accept(encode(pkt(seq=0)))
    r.accept(encode(pkt(seq=2**64 - 1)))  # must not build a 2**64-bit integer
    with pytest.raises(EnergyPacketError) as info:
        r.accept(encode(pkt(seq=1)))
    assert info.value.reason == ec.STALE
    with pytest.raises(EnergyPacketError) as info:
        r.accept(encode(pkt(seq=2**64 - 1)))
    assert info.value.reason == ec.REPLAYED


def test_windows_are_per_sender():
    r = EnergyReceiver()
    r.accept(encode(pkt(sender=1, seq=5)))
    r.accept(encode(pkt(sender=2, seq=5)))  # same seq, other sender: fine
    with pytest.raises(EnergyPacketError):
        r.accept(encode(pkt(sender=1, seq=5)))
    assert r.accepted_count == 2


def test_unexpected_sender():
    r = EnergyReceiver(allowed_senders=[1, 2])
    r.accept(encode(pkt(sender=2, seq=0)))
    with pytest.raises(EnergyPacketError) as info:
        r.accept(encode(pkt(sender=3, seq=0)))
    assert info.value.reason == ec.UNEXPECTED_SENDER
    assert r.counters[ec.UNEXPECTED_SENDER] == 1 and totals(r) == (1, 0.25)
    # the rejected sender got no window state: once allowed elsewhere it still starts fresh
    assert 3 not in r._windows


def test_rejected_packets_change_nothing_but_counters():
    """Each kind of rejection, interleaved with a valid stream, leaves totals and window alone."""
    s, r = EnergySender(1, key=KEY), EnergyReceiver(key=KEY, window=4, allowed_senders=[1])
    good = [s.pack(1.0, i) for i in range(6)]
    r.accept(good[4])
    signed = bytearray(good[5])
    bad_inputs = {
        ec.TRUNCATED: good[5][:50],
        ec.BAD_LENGTH: good[5] + b'\0',
        ec.BAD_MAGIC: b'XTEP' + good[5][4:],
        ec.BAD_CHECKSUM: bytes(signed[:30]) + bytes([signed[30] ^ 1]) + bytes(signed[31:]),
        ec.BAD_HMAC: good[5][:95] + bytes([good[5][95] ^ 1]),
        ec.BAD_ACK: craft(sender=1, seq=5, flags=ec.FLAG_HMAC | ec.FLAG_ACK, ack=(3, 2, 0.0), key=KEY),
        ec.MISSING_HMAC: encode(pkt(sender=1, seq=5)),
        ec.NEGATIVE: craft(sender=1, seq=5, energy=-1.0, flags=ec.FLAG_HMAC, key=KEY),
        ec.NON_FINITE: craft(sender=1, seq=5, energy=math.inf, flags=ec.FLAG_HMAC, key=KEY),
        ec.TOO_LARGE: craft(sender=1, seq=5, energy=2e3, flags=ec.FLAG_HMAC, key=KEY),
        ec.UNEXPECTED_SENDER: craft(sender=2, seq=5, flags=ec.FLAG_HMAC, key=KEY),
        ec.REPLAYED: good[4],
        ec.STALE: good[0],
        ec.BAD_TYPE: 'not bytes',
    }
    windows_before = dict(r._windows)
    for reason, data in bad_inputs.items():
        with pytest.raises(EnergyPacketError) as info:
            r.accept(data)
        assert info.value.reason == reason
        assert totals(r) == (1, 1.0), reason
        assert r._windows == windows_before, reason
    assert r.rejected_count == len(bad_inputs)
    assert all(r.counters[reason] == 1 for reason in bad_inputs)
    # seq 5 was presented many times in rejected forms; the real one is still new
    assert r.accept(good[5]).seq == 5
    assert r.accept(good[3]).seq == 3  # and the window still lets a reordered one in
    assert totals(r) == (3, 3.0)


def test_receiver_configuration_validation():
    with pytest.raises(ValueError, match='window'):
        EnergyReceiver(window=0)
    with pytest.raises(TypeError, match='key'):
        EnergyReceiver(key='secret')
    with pytest.raises(ValueError, match='allowed sender'):
        EnergyReceiver(allowed_senders=[-1])
    with pytest.raises(ValueError, match='max_energy_j'):
        EnergyReceiver(max_energy_j=-5)
