"""Property-based fuzzing of the energy-packet codec and receiver (hypothesis).

Properties, over more than 100 000 generated inputs in total (each hypothesis
example carries a batch of inputs; every test counts what it really ran and
asserts the count, see INPUT_COUNTS):

* decode() and EnergyReceiver.accept() never raise anything but
  EnergyPacketError, whatever they are given: random bytes, mutated valid
  packets (bit flips, byte overwrites, truncations, extensions, with or without
  the CRC/HMAC recomputed afterwards), and inputs of the wrong type;
* whatever is accepted carries finite energy in [0, max_energy_j], and a
  decoded packet re-encodes to exactly the input bytes (no malleability);
* the receiver accepts a (sender, seq) at most once, and accepts exactly what
  a reference model of the sliding window accepts; its totals are the exact sum
  of what it returned and a rejected input changes nothing but the counters.

The packet and stream generators read their decisions from one hypothesis-drawn
byte string per example (class Provider): a single binary draw is far cheaper
here than dozens of integer/float draws, and hypothesis still shrinks it.
Reproducible: derandomize=True, database=None.
"""

import array
import hashlib
import hmac
import math
import struct
import zlib

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

from coop_teleop_msgs import energy_codec as ec
from coop_teleop_msgs.energy_codec import EnergyPacket, EnergyPacketError, EnergyReceiver, decode, encode

KEY = b'K' * 32
OTHER_KEY = b'O' * 32
MAX_E = 50.0

BATCH = 10
INPUT_COUNTS = {}  # test name -> number of inputs actually fed to the codec


def fuzz_settings(n):
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# --- strategies ------------------------------------------------------------------

def crc_fix(buf: bytearray) -> None:
    if len(buf) >= ec.PACKET_SIZE:
        buf[60:64] = struct.pack('<I', zlib.crc32(bytes(buf[:60])))


def mac_fix(buf: bytearray, key: bytes) -> None:
    if len(buf) >= ec.PACKET_SIZE_HMAC:
        buf[64:96] = hmac.new(key, bytes(buf[:64]), hashlib.sha256).digest()


SPECIAL_ENERGIES = [0.0, -0.0, MAX_E, math.nextafter(MAX_E, math.inf), 5e-324, -5e-324,
                    math.inf, -math.inf, math.nan, -math.nan, 1e308, -1.0]


class Provider:
    """Reads fuzz decisions from a hypothesis-drawn byte string (zeros once exhausted).

    One cheap ``st.binary`` draw per example replaces dozens of slow
    integer/float draws; hypothesis still shrinks the bytes, so a failure
    shrinks towards all-zero decisions (a plain valid packet, no mutation).
    """

    def __init__(self, blob: bytes):
        self.blob, self.pos = blob, 0

    def take(self, n: int) -> bytes:
        out = self.blob[self.pos:self.pos + n]
        self.pos += n
        return out + bytes(n - len(out))

    def u8(self) -> int:
        return self.take(1)[0]

    def uint(self, nbytes: int) -> int:
        return int.from_bytes(self.take(nbytes), 'little')

    def choice(self, options):
        return options[self.u8() % len(options)]

    def energy(self) -> float:
        kind = self.u8() % 8
        if kind <= 4:   # plausible: uniform over [0, 1.25 * MAX_E]
            return 1.25 * MAX_E * self.uint(4) / 2**32
        if kind == 5:   # any binary64 bit pattern: NaNs, infinities, negatives, subnormals
            return struct.unpack('<d', self.take(8))[0]
        return self.choice(SPECIAL_ENERGIES)


def crafted_packet(d: Provider) -> bytearray:
    """Field-level packet, valid or not, with a correct CRC (and HMAC when flagged)."""
    # each header field is valid ~85 % of the time, so the value checks get reached too
    magic = d.choice([b'CTEP'] * 12 + [b'PETC', b'CTEp'])
    version = d.choice([2] * 12 + [0, 1])
    flags = d.choice([0, 1, 2, 3] * 3 + [4, 0x81])
    reserved = d.choice([0] * 12 + [1, 0x8000])
    if flags & 2 or d.u8() % 8 == 0:           # an acknowledgement, or (1/8) junk in its fields
        first = d.uint(8)
        ack = (first, d.choice([first, first + d.u8(), first - 1 if first else 0, d.uint(8)]) % 2**64,
               d.energy())
    else:
        ack = (0, 0, 0.0)
    header = struct.pack('<4sBBHIQqdQQd', magic, version, flags, reserved,
                         d.uint(4), d.uint(8), d.uint(8) - 2**63, d.energy(), *ack)
    buf = bytearray(header + struct.pack('<I', zlib.crc32(header)))
    if flags & 1:
        buf += hmac.new(d.choice([KEY, KEY, KEY, OTHER_KEY]), bytes(buf), hashlib.sha256).digest()
    return buf


def valid_packet(d: Provider) -> bytearray:
    energy = 2 * MAX_E * d.uint(4) / 2**32
    first = d.uint(8) // 2
    ack = ec.Ack(first, first + d.uint(4), 2 * MAX_E * d.uint(4) / 2**32) if d.u8() % 2 else None
    p = EnergyPacket(d.uint(4), d.uint(8), d.uint(8) - 2**63, energy, ack)
    return bytearray(encode(p, key=d.choice([None, KEY])))


def mutated_packet(d: Provider) -> bytes:
    """A valid or crafted packet, then 0-4 of: bit flip, byte overwrite, truncation,
    extension, CRC recomputed, HMAC recomputed (with the right or a wrong key)."""
    buf = valid_packet(d) if d.u8() % 2 else crafted_packet(d)
    for _ in range(d.u8() % 5):
        op, a, b = d.u8() % 6, d.u8(), d.u8()
        if op == 0 and buf:
            buf[a % len(buf)] ^= 1 << (b % 8)
        elif op == 1 and buf:
            buf[a % len(buf)] = b
        elif op == 2:
            del buf[a % (len(buf) + 1):]
        elif op == 3:
            buf += d.take(1 + b % 40)
        elif op == 4:
            crc_fix(buf)
        else:
            mac_fix(buf, KEY if b % 2 else OTHER_KEY)
    return bytes(buf)


keys = st.sampled_from([None, KEY, OTHER_KEY])
blobs = st.binary(min_size=BATCH * 100, max_size=BATCH * 100)  # ~70 bytes used per input

raw_bytes = st.one_of(
    st.binary(max_size=100),
    st.binary(min_size=60, max_size=100).map(lambda b: b'CTEP' + b),
    st.binary(min_size=56, max_size=96).map(lambda b: b'CTEP\x02\x00\x00\x00' + b),
    st.binary(min_size=56, max_size=96).map(lambda b: b'CTEP\x02\x01\x00\x00' + b),
    st.binary(min_size=56, max_size=96).map(lambda b: b'CTEP\x02\x03\x00\x00' + b),
)

# the same bytes in every container UInt8MultiArray.data (or a caller) might hand us
containers = st.sampled_from([
    bytes, bytearray, memoryview, list, tuple,
    lambda b: array.array('B', b), lambda b: array.array('i', list(b)),
    lambda b: np.frombuffer(b, dtype=np.uint8), lambda b: np.array(list(b), dtype=np.int64),
])

junk = st.one_of(
    st.none(), st.integers(), st.floats(), st.text(max_size=80), st.booleans(),
    st.lists(st.integers(-1000, 1000), max_size=80),
    st.lists(st.one_of(st.integers(0, 255), st.floats(), st.none(), st.booleans(),
                       st.text(max_size=2), st.binary(max_size=2)), max_size=80),
    st.tuples(st.integers(), st.floats()),
    st.dictionaries(st.integers(0, 255), st.integers(0, 255), max_size=5),
    st.builds(lambda tc, xs: memoryview(array.array(tc, xs)),
              st.sampled_from('bBhHiIlLqQfd'), st.lists(st.integers(0, 127), max_size=80)),
    st.builds(lambda dt, xs: np.array(xs, dtype=dt),
              st.sampled_from(['u1', 'i2', 'u8', 'f4', 'f8', 'c8', '?', 'U1', 'O']),
              st.lists(st.integers(0, 255), max_size=80)),
    st.builds(lambda b, i, v: list(b[:i]) + [v] + list(b[i + 1:]),
              st.binary(min_size=32, max_size=32).map(lambda b: bytes(valid_packet(Provider(b)))),
              st.integers(0, 71),
              st.one_of(st.integers(256, 2**70), st.integers(-2**70, -1), st.floats(), st.none())),
)


# --- the properties ------------------------------------------------------------------

def check_decode(data, key, max_e=MAX_E):
    """decode() must return a sane packet or raise EnergyPacketError, nothing else."""
    try:
        p = decode(data, key=key, max_energy_j=max_e)
    except EnergyPacketError as err:
        assert err.reason in ec.REASONS and err.reason in str(err)
        return None
    assert isinstance(p, EnergyPacket)
    assert math.isfinite(p.energy_j) and 0.0 <= p.energy_j <= max_e
    raw = bytes(data) if isinstance(data, (bytes, bytearray, memoryview)) else bytes(list(data))
    canonical = encode(p, key=key)
    # -0.0 J (energy, or acknowledged energy) is normalised to +0.0
    assert canonical == raw or (p.energy_j == 0.0 or (p.ack is not None and p.ack.energy_j == 0.0))
    if p.ack is not None:
        assert p.ack.first_seq <= p.ack.seq and math.isfinite(p.ack.energy_j) and p.ack.energy_j >= 0.0
    else:
        assert raw[36:60] == bytes(24)
    return p


def run_counted(name, n_examples, strategy, body):
    count = [0]

    @fuzz_settings(n_examples)
    @given(strategy)
    def run(args):
        count[0] += body(*args)

    run()
    INPUT_COUNTS[name] = count[0]
    return count[0]


def test_fuzz_decode_random_bytes():
    def body(blobs, key):
        for b in blobs:
            check_decode(b, key)
        return len(blobs)

    n = run_counted('random_bytes', 2000,
                    st.tuples(st.lists(raw_bytes, min_size=BATCH, max_size=BATCH), keys), body)
    assert n >= 20_000


def test_fuzz_decode_mutated_packets():
    accepted = [0]

    def body(blob, key, convert):
        d = Provider(blob)
        for _ in range(BATCH):
            if check_decode(convert(mutated_packet(d)), key) is not None:
                accepted[0] += 1
        return BATCH

    n = run_counted('mutated_packets', 4000, st.tuples(blobs, keys, containers), body)
    assert n >= 40_000
    # the generator must also reach the accepting path, or the properties are vacuous
    assert accepted[0] > 1000


def test_fuzz_decode_wrong_types():
    def body(items, key):
        for item in items:
            check_decode(item, key)
        return len(items)

    n = run_counted('wrong_types', 1000,
                    st.tuples(st.lists(junk, min_size=BATCH, max_size=BATCH), keys), body)
    assert n >= 10_000


WINDOW = 8
STREAM_LEN = 40


def stream(blob: bytes, key):
    """A stream of packets from senders 1..3 with small, colliding sequence numbers.

    ~1/5 are exact replays of earlier elements, ~1/10 carry arbitrary energy
    bit patterns (NaN, inf, negative, huge), ~1/10 have a flipped bit.
    """
    d = Provider(blob)
    out = []
    for _ in range(STREAM_LEN):
        kind = d.u8() % 10
        if kind <= 1 and out:
            out.append(out[d.u8() % len(out)])
            continue
        if kind == 7:                      # the receiver acknowledges a sender here
            out.append(('ack', d.choice([1, 2])))
            continue
        sender = d.choice([1, 1, 2, 3])
        seq = d.u8() % (3 * WINDOW + 1)
        energy = d.energy() if kind == 8 else MAX_E * d.uint(2) / 2**16
        header = struct.pack('<4sBBHIQqdQQd', b'CTEP', 2, 1 if key else 0, 0, sender, seq, 0, energy, 0, 0, 0.0)
        buf = bytearray(header + struct.pack('<I', zlib.crc32(header)))
        if key:
            buf += hmac.new(key, bytes(buf), hashlib.sha256).digest()
        if kind == 9:
            buf[d.u8() % len(buf)] ^= 1 << (d.u8() % 8)
        out.append(bytes(buf))
    return out


def test_fuzz_receiver_against_reference_window():
    accepted_total = [0]

    def body(blob, key, rx_key_choice):
        packets = stream(blob, key)
        rx_key = key if rx_key_choice else (OTHER_KEY if key is None else None)
        r = EnergyReceiver(key=rx_key, max_energy_j=MAX_E, window=WINDOW, allowed_senders=[1, 2])
        model = {}  # sender -> (top, set of accepted seqs)
        closed = {}  # sender -> highest acknowledged seq
        epoch = {}   # sender -> [L, R]
        seen = set()
        energy_sum = 0.0
        for data in packets:
            if isinstance(data, tuple):
                a = r.ack(data[1])
                if data[1] not in model:
                    assert a is None
                    continue
                closed[data[1]] = model[data[1]][0]
                assert (a.first_seq, a.seq, a.energy_j) == (epoch[data[1]][0], model[data[1]][0], epoch[data[1]][1])
                continue
            before = (r.accepted_count, r.accepted_energy_j, dict(r._windows))
            try:
                p = decode(data, key=rx_key, max_energy_j=MAX_E)
                expected = None
                if p.sender_id not in (1, 2):
                    expected = ec.UNEXPECTED_SENDER
                elif p.seq <= closed.get(p.sender_id, -1):
                    expected = ec.STALE
                elif p.sender_id in model:
                    top, got = model[p.sender_id]
                    if p.seq <= top and top - p.seq >= WINDOW:
                        expected = ec.STALE
                    elif p.seq in got:
                        expected = ec.REPLAYED
            except EnergyPacketError as err:
                p, expected = None, err.reason
            try:
                q = r.accept(data)
            except EnergyPacketError as err:
                assert err.reason == expected, (err.reason, expected)
                assert (r.accepted_count, r.accepted_energy_j, dict(r._windows)) == before
                continue
            assert expected is None, expected
            assert q == p and (q.sender_id, q.seq) not in seen
            assert math.isfinite(q.energy_j) and 0.0 <= q.energy_j <= MAX_E
            seen.add((q.sender_id, q.seq))
            top, got = model.get(q.sender_id, (q.seq, set()))
            if q.sender_id not in model or q.seq - top >= WINDOW:
                epoch[q.sender_id] = [q.seq, 0.0]
            epoch[q.sender_id][1] += q.energy_j
            model[q.sender_id] = (max(top, q.seq), got | {q.seq})
            energy_sum += q.energy_j
        assert r.accepted_count == len(seen) and r.accepted_energy_j == energy_sum
        assert r.accepted_count + r.rejected_count == sum(not isinstance(x, tuple) for x in packets)
        assert sum(r.counters.values()) == r.rejected_count
        accepted_total[0] += r.accepted_count
        return len(packets)

    n = run_counted('receiver_stream', 1000,
                    st.tuples(st.binary(min_size=STREAM_LEN * 10, max_size=STREAM_LEN * 10),
                              st.sampled_from([None, KEY]),
                              st.sampled_from([True, True, True, False])), body)
    assert n >= 40_000
    assert accepted_total[0] > 5000  # plenty of accepts, so the model comparison has teeth


def test_total_inputs_at_least_100k():
    """Runs last in this file (pytest keeps file order): the batch totals add up."""
    expected = {'random_bytes', 'mutated_packets', 'wrong_types', 'receiver_stream'}
    if set(INPUT_COUNTS) == expected:  # skip the check when a subset was selected with -k
        assert sum(INPUT_COUNTS.values()) >= 100_000, INPUT_COUNTS
