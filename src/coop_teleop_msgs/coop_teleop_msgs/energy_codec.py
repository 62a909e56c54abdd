"""Energy-packet codec: the bytes that carry energy from one tank to the other.

Why this module is strict
-------------------------
The passivity layer (thesis ch. 2.4, eqs. 2.12-2.13) moves energy between the
master tank and the slave tank in packets: the sending tank subtracts
``E_j^-(k)`` from its level and the receiving tank adds whatever arrives as
``E_j^+(k)``.  Passivity of the whole system (2.8, 2.9) holds only if the
*channel never creates energy*.  A lost packet merely loses energy, which is
safe; but a duplicated, replayed, corrupted or forged packet would add energy
that was never taken out of the other tank.  So the receiving side must accept
each packet at most once, only when it is intact (and, with a shared key,
authentic), and only when the amount is a finite, non-negative, plausible
number (and, since version 2, carries a well-formed acknowledgement).  Every rejection is a typed :class:`EnergyPacketError` with a
``reason`` from :data:`REASONS`, so a node can count rejections per reason.

The packets travel as the ``data`` of a ``std_msgs/UInt8MultiArray``; this
module is ROS-free and takes/returns plain ``bytes``.

Wire format (version 2, little-endian, fixed size)
--------------------------------------------------
======  ====  ==========  ==================================================
offset  size  type        field
======  ====  ==========  ==================================================
0       4     bytes       magic ``b'CTEP'`` (Coop Teleop Energy Packet)
4       1     u8          version, ``2``
5       1     u8          flags: bit 0 = HMAC present, bit 1 = acknowledgement
                          present; bits 2-7 must be 0
6       2     u16         reserved, must be 0
8       4     u32         sender id
12      8     u64         sequence number (per sender, increasing)
20      8     i64         stamp: ROS time of sending, nanoseconds
28      8     f64         energy in joules (IEEE-754 binary64), finite, >= 0
36      8     u64         ack_first_seq L: first sequence number of the peer's
                          packets this acknowledgement covers
44      8     u64         ack_seq H: highest sequence number accepted from the
                          peer (L <= H)
52      8     f64         ack_energy_j R: energy accepted from the peer's
                          packets L..H, finite, >= 0
60      4     u32         CRC-32 (``zlib.crc32``) of bytes 0..59
64      32    bytes       only if flags bit 0: HMAC-SHA256 of bytes 0..63,
                          keyed with the shared secret
======  ====  ==========  ==================================================

A packet is therefore exactly 64 bytes without HMAC and 96 bytes with it.
Without flag bit 1 the three acknowledgement fields must be zero.
The CRC catches accidental corruption only (anyone can recompute it); the HMAC
is what authenticates the sender when a key is configured.

Acknowledgements: energy lost in the channel goes back to its sender
---------------------------------------------------------------------
Under loss the SETP of (2.12)/(2.13) leaks: every lost packet takes beta E
with it, and at 20 % loss both tanks run dry within seconds. So each packet
may carry an acknowledgement of the packets received from the peer: "of your
packets L..H I accepted R joules, and I will never accept any other packet
numbered <= H". The receiver makes the second half true by refusing
(``STALE``) every packet at or below the highest number it has acknowledged.
The sender, which knows what it put into L..H, then books the difference
back into its tank (:meth:`EnergySender.process_ack`): each joule either
arrived exactly once or came back exactly once, never both, so the channel
still creates nothing. Acknowledgements are cumulative and idempotent, so a
lost, duplicated or reordered one costs nothing; they are covered by the CRC
and, with a key, by the HMAC (without a key anyone who can forge a packet
can also forge an acknowledgement, as for the energy itself).

Decoding order
--------------
:func:`decode` checks, in this order, and stops at the first failure:
input type (``BAD_TYPE``), minimum length (``TRUNCATED``), magic, version,
flags, reserved, exact length for the flags (``TRUNCATED``/``BAD_LENGTH``),
CRC, HMAC presence/validity (``MISSING_HMAC``, ``UNEXPECTED_HMAC``,
``BAD_HMAC``), then the energy value (``NON_FINITE``, ``NEGATIVE``,
``TOO_LARGE``) and the acknowledgement (``BAD_ACK``).  Structure, then
integrity, then authenticity, then meaning.
:class:`EnergyReceiver` adds ``UNEXPECTED_SENDER``, ``REPLAYED`` and ``STALE``.

Errors in the *caller's configuration* (a ``str`` key, a negative
``max_energy_j``, an invalid :class:`EnergyPacket`) raise plain ``TypeError``
or ``ValueError``; errors in the *received data* always raise
:class:`EnergyPacketError` and nothing else.
"""

from __future__ import annotations

import array
import hashlib
import hmac
import math
import numbers
import operator
import struct
import zlib
from dataclasses import dataclass
from typing import Iterable

__all__ = [
    'MAGIC', 'VERSION', 'FLAG_HMAC', 'PACKET_SIZE', 'PACKET_SIZE_HMAC',
    'EnergyPacket', 'EnergyPacketError', 'REASONS',
    'BAD_TYPE', 'TRUNCATED', 'BAD_LENGTH', 'BAD_MAGIC', 'BAD_VERSION',
    'BAD_FLAGS', 'BAD_RESERVED', 'BAD_CHECKSUM', 'MISSING_HMAC',
    'UNEXPECTED_HMAC', 'BAD_HMAC', 'NON_FINITE', 'NEGATIVE', 'TOO_LARGE',
    'UNEXPECTED_SENDER', 'REPLAYED', 'STALE', 'BAD_ACK', 'FLAG_ACK',
    'encode', 'decode', 'peek_header', 'EnergyReceiver', 'EnergySender', 'Ack',
]

MAGIC = b'CTEP'
VERSION = 2
FLAG_HMAC = 0x01
FLAG_ACK = 0x02
_KNOWN_FLAGS = FLAG_HMAC | FLAG_ACK

_HEADER = struct.Struct('<4sBBHIQqdQQd')   # everything the CRC covers
_CRC = struct.Struct('<I')
_HMAC_SIZE = hashlib.sha256().digest_size  # 32
HEADER_SIZE = _HEADER.size                 # 60
PACKET_SIZE = HEADER_SIZE + _CRC.size      # 64
PACKET_SIZE_HMAC = PACKET_SIZE + _HMAC_SIZE  # 96

_U32_MAX = 2**32 - 1
_U64_MAX = 2**64 - 1
_I64_MIN, _I64_MAX = -2**63, 2**63 - 1

# --- rejection reasons (the complete, fixed set) ---------------------------
BAD_TYPE = 'BAD_TYPE'                    # not bytes-like / not a sequence of 0..255
TRUNCATED = 'TRUNCATED'                  # shorter than the format requires
BAD_LENGTH = 'BAD_LENGTH'                # longer than the format allows
BAD_MAGIC = 'BAD_MAGIC'                  # not an energy packet at all
BAD_VERSION = 'BAD_VERSION'              # unknown format version
BAD_FLAGS = 'BAD_FLAGS'                  # unknown flag bits set
BAD_RESERVED = 'BAD_RESERVED'            # reserved field non-zero
BAD_CHECKSUM = 'BAD_CHECKSUM'            # CRC-32 mismatch (corruption)
MISSING_HMAC = 'MISSING_HMAC'            # a key is configured, packet has no HMAC
UNEXPECTED_HMAC = 'UNEXPECTED_HMAC'      # packet has an HMAC, no key configured
BAD_HMAC = 'BAD_HMAC'                    # HMAC wrong (tampered or wrong key)
NON_FINITE = 'NON_FINITE'                # NaN or +-inf joules
NEGATIVE = 'NEGATIVE'                    # negative joules
TOO_LARGE = 'TOO_LARGE'                  # more than max_energy_j
UNEXPECTED_SENDER = 'UNEXPECTED_SENDER'  # sender id not in allowed_senders
REPLAYED = 'REPLAYED'                    # sequence number already accepted
STALE = 'STALE'                          # sequence number older than the window, or acknowledged
BAD_ACK = 'BAD_ACK'                      # malformed acknowledgement fields

REASONS = frozenset({
    BAD_TYPE, TRUNCATED, BAD_LENGTH, BAD_MAGIC, BAD_VERSION, BAD_FLAGS,
    BAD_RESERVED, BAD_CHECKSUM, MISSING_HMAC, UNEXPECTED_HMAC, BAD_HMAC,
    NON_FINITE, NEGATIVE, TOO_LARGE, UNEXPECTED_SENDER, REPLAYED, STALE, BAD_ACK,
})


class EnergyPacketError(ValueError):
    """A received energy packet was rejected.

    ``reason`` is one of the constants in :data:`REASONS`; ``detail`` is a
    human-readable explanation.  ``str(err)`` starts with the reason.
    """

    def __init__(self, reason: str, detail: str = ''):
        if reason not in REASONS:  # programming error inside this module
            raise AssertionError(f'unknown rejection reason {reason!r}')
        self.reason = reason
        self.detail = detail
        super().__init__(f'{reason}: {detail}' if detail else reason)

    def __reduce__(self):  # keep picklable despite the custom __init__
        return (type(self), (self.reason, self.detail))


def _check_int(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool):
        raise TypeError(f'{name} must be an integer, not bool')
    try:
        v = operator.index(value)
    except TypeError:
        raise TypeError(f'{name} must be an integer, got {type(value).__name__}') from None
    if not lo <= v <= hi:
        raise ValueError(f'{name}={v} is outside [{lo}, {hi}]')
    return v


def _check_energy(value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f'energy_j must be a real number, got {type(value).__name__}')
    e = float(value)
    if not math.isfinite(e):
        raise ValueError(f'energy_j={e} is not finite')
    if e < 0.0:
        raise ValueError(f'energy_j={e} is negative; the channel only carries energy >= 0')
    return e + 0.0  # turns -0.0 into +0.0


@dataclass(frozen=True)
class EnergyPacket:
    """One transfer of energy from a sending tank to a receiving tank.

    sender_id: u32 id of the sending tank; seq: u64 per-sender sequence number;
    stamp_ns: i64 ROS time of sending in nanoseconds; energy_j: joules, finite
    and >= 0; ack: None or an :class:`Ack` of the packets received from the
    peer.  Construction validates the fields (``TypeError``/``ValueError``)
    so an invalid packet cannot exist.
    """

    sender_id: int
    seq: int
    stamp_ns: int
    energy_j: float
    ack: 'Ack | None' = None

    def __post_init__(self):
        object.__setattr__(self, 'sender_id', _check_int('sender_id', self.sender_id, 0, _U32_MAX))
        object.__setattr__(self, 'seq', _check_int('seq', self.seq, 0, _U64_MAX))
        object.__setattr__(self, 'stamp_ns', _check_int('stamp_ns', self.stamp_ns, _I64_MIN, _I64_MAX))
        object.__setattr__(self, 'energy_j', _check_energy(self.energy_j))
        object.__setattr__(self, 'ack', _check_ack(self.ack))


def _check_ack(ack) -> 'Ack | None':
    """None, or a checked copy of the Ack ``ack`` (its fields are checked again: a frozen
    dataclass can still be changed with object.__setattr__)."""
    if ack is None:
        return None
    if not isinstance(ack, Ack):
        raise TypeError(f'ack must be an Ack or None, got {type(ack).__name__}')
    return Ack(ack.first_seq, ack.seq, ack.energy_j)


@dataclass(frozen=True)
class Ack:
    """"Of your packets ``first_seq``..``seq`` I accepted ``energy_j`` joules, and no other
    packet numbered <= ``seq`` will ever be accepted." (see the module docstring)"""

    first_seq: int
    seq: int
    energy_j: float

    def __post_init__(self):
        object.__setattr__(self, 'first_seq', _check_int('ack first_seq', self.first_seq, 0, _U64_MAX))
        object.__setattr__(self, 'seq', _check_int('ack seq', self.seq, 0, _U64_MAX))
        if self.first_seq > self.seq:
            raise ValueError(f'ack first_seq {self.first_seq} > seq {self.seq}')
        object.__setattr__(self, 'energy_j', _check_energy(self.energy_j))


def _checked(cls, **fields):
    """An EnergyPacket or Ack from field values its caller has already checked (decode checks
    what it unpacks): built without running the construction checks a second time."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


def _check_key(key) -> bytes | None:
    if key is None:
        return None
    if not isinstance(key, (bytes, bytearray, memoryview)):
        raise TypeError(f'key must be bytes or None, got {type(key).__name__}'
                        + (' (encode the string first)' if isinstance(key, str) else ''))
    key = bytes(key)
    if not key:
        raise ValueError('key must not be empty (use None for no HMAC)')
    return key


def _check_max_energy(max_energy_j) -> float:
    if isinstance(max_energy_j, bool) or not isinstance(max_energy_j, numbers.Real):
        raise TypeError(f'max_energy_j must be a real number, got {type(max_energy_j).__name__}')
    m = float(max_energy_j)
    if math.isnan(m) or m < 0.0:
        raise ValueError(f'max_energy_j={m} must be >= 0 (inf disables the limit)')
    return m


def _mac(key: bytes, msg: bytes) -> bytes:
    return hmac.new(key, msg, hashlib.sha256).digest()


def encode(packet: EnergyPacket, key: bytes | None = None) -> bytes:
    """Serialise ``packet`` to the wire format; append an HMAC if ``key`` is given.

    The packet is re-validated (ValueError/TypeError for out-of-range ids,
    non-finite or negative energy), so nothing that decode would reject as
    malformed can be produced here.
    """
    if not isinstance(packet, EnergyPacket):
        raise TypeError(f'packet must be an EnergyPacket, got {type(packet).__name__}')
    key = _check_key(key)
    # Re-run the field checks: a frozen dataclass can still be bypassed with
    # object.__setattr__, and a bad packet must never reach the wire.
    return _serialise(EnergyPacket(packet.sender_id, packet.seq, packet.stamp_ns, packet.energy_j, packet.ack), key)


def _serialise(p: EnergyPacket, key: bytes | None) -> bytes:
    """The wire bytes of ``p``, a packet validated by its construction, and a checked ``key``."""
    flags = (FLAG_HMAC if key is not None else 0) | (FLAG_ACK if p.ack is not None else 0)
    a = p.ack if p.ack is not None else Ack(0, 0, 0.0)
    header = _HEADER.pack(MAGIC, VERSION, flags, 0, p.sender_id, p.seq, p.stamp_ns, p.energy_j,
                          a.first_seq, a.seq, a.energy_j)
    body = header + _CRC.pack(zlib.crc32(header))
    if key is not None:
        body += _mac(key, body)
    return body


def _as_bytes(data) -> bytes:
    """Turn the accepted input types into bytes, or raise EnergyPacketError(BAD_TYPE).

    bytes, bytearray, 1-byte memoryviews and array.array('B') are taken as raw
    bytes; list, tuple, other array.array types and 1-D numpy integer arrays
    must hold integers 0..255 (this is how UInt8MultiArray.data arrives).
    """
    if isinstance(data, bytes):
        return data
    if isinstance(data, bytearray):
        return bytes(data)
    try:
        if isinstance(data, memoryview):
            if data.format not in ('B', 'b', 'c') or data.ndim != 1:
                raise EnergyPacketError(
                    BAD_TYPE, f'memoryview must be 1-D with 1-byte items, got format '
                              f'{data.format!r} ndim {data.ndim}')
            return data.tobytes()
        if isinstance(data, array.array) and data.typecode == 'B':
            return data.tobytes()
        if isinstance(data, (list, tuple, array.array)):
            seq = data
        elif type(data).__module__ == 'numpy' and type(data).__name__ == 'ndarray':
            if data.ndim != 1 or data.dtype.kind not in 'iu':
                raise EnergyPacketError(
                    BAD_TYPE, f'numpy array must be 1-D integer, got {data.dtype} ndim {data.ndim}')
            seq = data
        else:
            raise EnergyPacketError(
                BAD_TYPE, f'expected bytes-like or a sequence of ints 0-255, got {type(data).__name__}')
        n = len(seq)
        if n > PACKET_SIZE_HMAC:  # do not walk arbitrarily long lists
            raise EnergyPacketError(
                BAD_LENGTH, f'{n} bytes, an energy packet is {PACKET_SIZE} or {PACKET_SIZE_HMAC}')
        out = bytearray(n)
        for i, item in enumerate(seq):
            if isinstance(item, bool):
                raise EnergyPacketError(BAD_TYPE, f'element {i} is a bool, not a byte value')
            try:
                v = operator.index(item)
            except TypeError:
                raise EnergyPacketError(
                    BAD_TYPE, f'element {i} is {type(item).__name__}, not an integer') from None
            if not 0 <= v <= 255:
                raise EnergyPacketError(BAD_TYPE, f'element {i} is {v}, not a byte value 0-255')
            out[i] = v
        return bytes(out)
    except EnergyPacketError:
        raise
    except Exception as exc:  # e.g. released memoryview, exotic array subclasses
        raise EnergyPacketError(BAD_TYPE, f'cannot read input as bytes: {exc!r}') from exc


def peek_header(data) -> tuple[int, int, int] | None:
    """(stamp ns, seq, acknowledged seq or -1) from the header of a packet this process sent
    itself, for the analysis of a run's own telemetry; None if ``data`` has not a packet's size
    and magic. Nothing is checked or authenticated: received packets go through :func:`decode`."""
    buf = _as_bytes(data)
    if len(buf) not in (PACKET_SIZE, PACKET_SIZE_HMAC) or buf[:4] != MAGIC:
        return None
    _, _, flags, _, _, seq, stamp, _, _, ack_seq, _ = _HEADER.unpack_from(buf)
    return stamp, seq, ack_seq if flags & FLAG_ACK else -1


def decode(data, key: bytes | None = None, max_energy_j: float = 1e3) -> EnergyPacket:
    """Parse and validate one received packet; raise EnergyPacketError if it is not acceptable.

    ``key``: if given, the packet must carry a valid HMAC made with this key
    (``MISSING_HMAC``/``BAD_HMAC`` otherwise); if None, a packet carrying an
    HMAC is rejected as ``UNEXPECTED_HMAC`` (a key mismatch between the two
    sides is a misconfiguration that must be loud, not silently unauthenticated).
    ``max_energy_j``: largest plausible amount in one packet (``TOO_LARGE``).

    decode is stateless: it does not detect replays; use EnergyReceiver for that.
    """
    key = _check_key(key)
    max_e = _check_max_energy(max_energy_j)
    buf = _as_bytes(data)
    n = len(buf)
    if n < PACKET_SIZE:
        raise EnergyPacketError(TRUNCATED, f'{n} bytes, need at least {PACKET_SIZE}')
    magic, version, flags, reserved, sender, seq, stamp, energy, ack_first, ack_seq, ack_e = _HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise EnergyPacketError(BAD_MAGIC, f'magic {magic!r}, expected {MAGIC!r}')
    if version != VERSION:
        raise EnergyPacketError(BAD_VERSION, f'version {version}, this codec reads {VERSION}')
    if flags & ~_KNOWN_FLAGS:
        raise EnergyPacketError(BAD_FLAGS, f'unknown flag bits 0x{flags & ~_KNOWN_FLAGS:02x}')
    if reserved != 0:
        raise EnergyPacketError(BAD_RESERVED, f'reserved field is 0x{reserved:04x}, must be 0')
    has_mac = bool(flags & FLAG_HMAC)
    expected = PACKET_SIZE_HMAC if has_mac else PACKET_SIZE
    if n < expected:
        raise EnergyPacketError(TRUNCATED, f'{n} bytes, flags 0x{flags:02x} need {expected}')
    if n > expected:
        raise EnergyPacketError(BAD_LENGTH, f'{n} bytes, flags 0x{flags:02x} need exactly {expected}')
    (crc,) = _CRC.unpack_from(buf, HEADER_SIZE)
    actual = zlib.crc32(buf[:HEADER_SIZE])
    if crc != actual:
        raise EnergyPacketError(BAD_CHECKSUM, f'CRC-32 0x{crc:08x} != computed 0x{actual:08x}')
    if key is not None and not has_mac:
        raise EnergyPacketError(MISSING_HMAC, 'a key is configured but the packet carries no HMAC')
    if key is None and has_mac:
        raise EnergyPacketError(UNEXPECTED_HMAC, 'the packet carries an HMAC but no key is configured')
    if key is not None:
        if not hmac.compare_digest(buf[PACKET_SIZE:], _mac(key, buf[:PACKET_SIZE])):
            raise EnergyPacketError(BAD_HMAC, 'HMAC-SHA256 does not match (tampered or wrong key)')
    if not math.isfinite(energy):
        raise EnergyPacketError(NON_FINITE, f'energy {energy!r} J is not finite')
    if energy < 0.0:
        raise EnergyPacketError(NEGATIVE, f'energy {energy!r} J is negative')
    if energy > max_e:
        raise EnergyPacketError(TOO_LARGE, f'energy {energy!r} J exceeds max_energy_j={max_e!r}')
    ack = None
    if flags & FLAG_ACK:
        if not (math.isfinite(ack_e) and ack_e >= 0.0) or ack_first > ack_seq:
            raise EnergyPacketError(BAD_ACK, f'acknowledgement L={ack_first} H={ack_seq} R={ack_e!r} J '
                                             f'(need L <= H, R finite and >= 0)')
        ack = _checked(Ack, first_seq=ack_first, seq=ack_seq, energy_j=ack_e + 0.0)   # + 0.0: -0.0 -> +0.0
    elif ack_first or ack_seq or ack_e != 0.0 or math.copysign(1.0, ack_e) < 0:
        raise EnergyPacketError(BAD_ACK, 'acknowledgement fields set without the acknowledgement flag')
    # the struct formats bound the integers (u32, u64, i64) as the packet's fields require
    return _checked(EnergyPacket, sender_id=sender, seq=seq, stamp_ns=stamp, energy_j=energy + 0.0, ack=ack)


class EnergyReceiver:
    """Receiving end: decode, check the sender, and accept each sequence number at most once.

    Replay protection is the sliding-window bitmap of IPsec (RFC 4303 3.4.3),
    kept per sender: with ``top`` the highest sequence number accepted so far,
    a packet is accepted if its seq is above ``top`` or within the last
    ``window`` numbers (``top - window < seq <= top``) and not yet seen.
    Reordered packets inside the window are therefore still accepted (their
    energy is not lost); duplicates are ``REPLAYED``; anything at or below
    ``top - window`` is ``STALE`` (rejecting it may lose energy but can never
    create any).  A rejected packet changes nothing except the rejection
    counters.

    ``.accept(data)`` returns the packet or raises EnergyPacketError (after
    counting it).  Totals: ``accepted_count``, ``accepted_energy_j``,
    ``rejected_count``, and ``counters`` (reason -> rejections, every reason
    present).

    Acknowledgements (version 2): :meth:`ack` returns what has been accepted
    from a sender in its current *epoch* (L = first seq of the epoch, H = top,
    R = energy accepted since L) and from then on refuses every packet of that
    sender numbered <= H (``STALE``), so that the sender may book the rest of
    L..H back (:meth:`EnergySender.process_ack`). A new epoch starts with the
    first packet of a sender and whenever its sequence number jumps ahead by a
    window or more (a restarted sender resumes at a much higher number).

    Caveats (by design, documented): without a key, anyone who can publish on
    the topic can forge a packet with a correct CRC; a forged very high seq
    then makes the real sender's packets STALE (energy is lost, never created).
    A sender that restarts at seq 0 is STALE/REPLAYED until it passes its old
    numbers; let it resume above them (EnergySender(first_seq=...)).  Not
    thread-safe: call from one thread (one rclpy callback group).
    """

    def __init__(self, key: bytes | None = None, max_energy_j: float = 1e3,
                 window: int = 1024, allowed_senders: Iterable[int] | None = None):
        self._key = _check_key(key)
        self._max_energy_j = _check_max_energy(max_energy_j)
        self._window = _check_int('window', window, 1, 2**20)
        self._mask = (1 << self._window) - 1
        if allowed_senders is None:
            self._allowed = None
        else:
            self._allowed = frozenset(_check_int('allowed sender id', s, 0, _U32_MAX)
                                      for s in allowed_senders)
        self._windows: dict[int, tuple[int, int]] = {}  # sender -> (top seq, bitmap)
        self._epochs: dict[int, list] = {}     # sender -> [first seq L of the epoch, energy R accepted since L]
        self._closed: dict[int, int] = {}      # sender -> highest seq acknowledged (or skipped): refused from now on
        self._counters = {r: 0 for r in sorted(REASONS)}
        self._accepted_count = 0
        self._accepted_energy_j = 0.0
        self._rejected_count = 0

    @property
    def window(self) -> int:
        return self._window

    @property
    def counters(self) -> dict[str, int]:
        """Rejections per reason (a copy; every reason is present, zeros included)."""
        return dict(self._counters)

    @property
    def accepted_count(self) -> int:
        return self._accepted_count

    @property
    def accepted_energy_j(self) -> float:
        return self._accepted_energy_j

    @property
    def rejected_count(self) -> int:
        return self._rejected_count

    def _replay_check(self, packet: EnergyPacket) -> tuple[int, int]:
        """Return the sender's window state after accepting packet, or raise REPLAYED/STALE.

        Pure: does not modify self, so a rejection leaves the window untouched.
        """
        s = packet.seq
        closed = self._closed.get(packet.sender_id, -1)
        if s <= closed:
            raise EnergyPacketError(
                STALE, f'sender {packet.sender_id} seq {s} is at or below {closed}, already acknowledged')
        state = self._windows.get(packet.sender_id)
        if state is None:
            return s, 1
        top, bits = state
        if s > top:
            shift = s - top
            # never shift by a huge amount: seq may jump by up to 2**64
            bits = ((bits << shift) | 1) & self._mask if shift < self._window else 1
            return s, bits
        offset = top - s
        if offset >= self._window:
            raise EnergyPacketError(
                STALE, f'sender {packet.sender_id} seq {s} is {offset} behind the newest '
                       f'({top}), outside the window of {self._window}')
        if (bits >> offset) & 1:
            raise EnergyPacketError(REPLAYED, f'sender {packet.sender_id} seq {s} was already accepted')
        return top, bits | (1 << offset)

    def accept(self, data) -> EnergyPacket:
        """Decode ``data``, check sender and replay window; return the packet or raise.

        On success the packet's energy is added to ``accepted_energy_j``; the
        caller adds it to its tank.  On failure EnergyPacketError is raised and
        only ``counters``/``rejected_count`` change.
        """
        try:
            packet = decode(data, key=self._key, max_energy_j=self._max_energy_j)
            if self._allowed is not None and packet.sender_id not in self._allowed:
                raise EnergyPacketError(
                    UNEXPECTED_SENDER, f'sender {packet.sender_id} is not in allowed_senders')
            new_state = self._replay_check(packet)
        except EnergyPacketError as err:
            self._counters[err.reason] += 1
            self._rejected_count += 1
            raise
        sid = packet.sender_id
        old = self._windows.get(sid)
        if old is None or packet.seq - old[0] >= self._window:
            # a new epoch: the first packet, or a jump of a window or more. A packet numbered
            # below L accepted later only adds to R: the sender then books back less, never more.
            self._epochs[sid] = [packet.seq, 0.0]
        self._windows[sid] = new_state
        self._epochs[sid][1] += packet.energy_j
        self._accepted_count += 1
        self._accepted_energy_j += packet.energy_j
        return packet

    def ack(self, sender_id: int) -> 'Ack | None':
        """The acknowledgement to send to ``sender_id`` (None if nothing was accepted from it yet).

        From this call on, every packet of that sender numbered <= the acknowledged top is
        refused (``STALE``): that is what lets the sender book the unacknowledged rest back.
        """
        epoch = self._epochs.get(sender_id)
        if epoch is None:
            return None
        top = self._windows[sender_id][0]
        self._closed[sender_id] = top
        return Ack(epoch[0], top, epoch[1])


class EnergySender:
    """Sending end: stamps packets with an increasing sequence number and encodes them.

    ``pack(energy_j, stamp_ns)`` returns the bytes to publish; the caller must
    already have taken ``energy_j`` out of its tank.  ``sent_energy_j`` and
    ``sent_count`` total what was packed.  If the packet is invalid (negative
    or non-finite energy, stamp outside i64) ValueError/TypeError is raised and
    neither the sequence number nor the totals advance.
    """

    MAX_UNACKED = 1 << 17     # packets remembered for acknowledgements (older ones are never booked back)

    def __init__(self, sender_id: int, key: bytes | None = None, first_seq: int = 0):
        self._sender_id = _check_int('sender_id', sender_id, 0, _U32_MAX)
        self._key = _check_key(key)
        self._next_seq = _check_int('first_seq', first_seq, 0, _U64_MAX)
        self._first_seq = self._next_seq
        self._sent_energy_j = 0.0
        self._sent_count = 0
        # cumulative energy sent through seq = _cum_start + i is _cum[i] (consecutive numbers)
        self._cum: list[float] = []
        self._cum_start = self._next_seq
        self._epoch = None              # L of the peer's current acknowledgement epoch
        self._epoch_base = 0.0          # energy sent before max(L, first seq)
        self._epoch_booked = 0.0        # energy of L..acked booked back in this epoch
        self._acked = -1                # highest seq acknowledged so far
        self._reclaimed_j = 0.0

    @property
    def reclaimed_energy_j(self) -> float:
        """Energy booked back from acknowledgements: lost in the channel, returned to the sender."""
        return self._reclaimed_j

    def _cum_through(self, seq: int) -> float | None:
        if seq < self._first_seq:
            return 0.0
        i = seq - self._cum_start
        return self._cum[i] if 0 <= i < len(self._cum) else None

    def process_ack(self, ack: 'Ack') -> float:
        """Energy to book back into the sending tank for the peer's acknowledgement ``ack`` (>= 0).

        Of the packets ``ack.first_seq``..``ack.seq`` the peer accepted ``ack.energy_j`` and
        will accept no other: the rest of what was sent in that range was lost. Only what was
        not booked back before is returned, so repeated, reordered or stale acknowledgements
        return 0. An acknowledgement of numbers this sender never used returns 0. When the
        epoch started before this sender did (it restarted), the peer's R also counts packets
        of the earlier sender, so less is booked back than was lost: never more.
        """
        if not isinstance(ack, Ack):
            raise TypeError(f'ack must be an Ack, got {type(ack).__name__}')
        L, H = ack.first_seq, ack.seq
        if H < self._first_seq or H >= self._next_seq:
            return 0.0
        if self._epoch is None or L > self._epoch:
            base = self._cum_through(max(L, self._first_seq) - 1)
            if base is None:
                return 0.0
            self._epoch, self._epoch_base, self._epoch_booked = L, base, 0.0
        elif L < self._epoch or H <= self._acked:
            return 0.0
        through = self._cum_through(H)
        if through is None:
            return 0.0
        self._acked = H
        sent = through - self._epoch_base
        # the two sides add the same amounts in different orders: keep a rounding margin
        credit = (sent - ack.energy_j) - self._epoch_booked - 1e-12 * max(sent, 0.0)
        drop = H - self._cum_start            # keep the entry at H (base of a later epoch)
        if drop > 4096:
            del self._cum[:drop]
            self._cum_start += drop
        if credit <= 0.0:
            return 0.0
        self._epoch_booked += credit
        self._reclaimed_j += credit
        return credit

    @property
    def sender_id(self) -> int:
        return self._sender_id

    @property
    def next_seq(self) -> int:
        return self._next_seq

    @property
    def sent_energy_j(self) -> float:
        return self._sent_energy_j

    @property
    def sent_count(self) -> int:
        return self._sent_count

    def pack(self, energy_j: float, stamp_ns: int, ack: 'Ack | None' = None) -> bytes:
        """Encode one packet carrying ``energy_j`` joules, sent at ``stamp_ns`` (and ``ack``)."""
        if self._next_seq > _U64_MAX:
            raise OverflowError(f'sender {self._sender_id} exhausted its u64 sequence numbers')
        # the checks of EnergyPacket's construction that the sender's own id and number do not need
        packet = _checked(EnergyPacket, sender_id=self._sender_id, seq=self._next_seq,
                          stamp_ns=_check_int('stamp_ns', stamp_ns, _I64_MIN, _I64_MAX),
                          energy_j=_check_energy(energy_j), ack=_check_ack(ack))
        data = _serialise(packet, self._key)             # the packet and the key are checked
        self._next_seq += 1
        self._sent_count += 1
        self._sent_energy_j += packet.energy_j
        self._cum.append(self._sent_energy_j)
        if len(self._cum) > self.MAX_UNACKED:       # a peer that never acknowledges: forget the oldest
            del self._cum[:len(self._cum) - self.MAX_UNACKED]
            self._cum_start = self._next_seq - len(self._cum)
        return data
