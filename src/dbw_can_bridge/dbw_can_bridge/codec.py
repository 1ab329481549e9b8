"""DBW frame codec: cantools for the signal layout, plus rolling counters and CRC-8.

Encoding is strict: an unknown frame or signal, a non-finite value or one outside the
DBC range raises EncodeError, so a sender can never put a silently clipped command on the
bus. Decoding never raises: it returns a Decoded frame or a Rejected one with a typed
reason, in the order a receiver must check them (ID, DLC, CRC, counter, signal ranges).

Integrity (chosen by the DBW profile): ``crc8_counter`` (the bench's own eco_dbw frames)
or ``none`` (frames without counter or checksum, e.g. PACMod 3; then undefined bits must
be 0, which rejects random data).

CRC: CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF) over the 11-bit ID as two bytes,
low byte first, followed by data bytes 0..6; the result is byte 7.

Freshness: a frame with a FRESHNESS_HI signal carries a longer freshness value,
``FRESHNESS_HI << 4 | COUNTER`` (16 bits for 12 high bits), so a frame captured 16 frames
earlier is stale, not fresh; `counter` in encode/decode is then that whole value.

Authentication (optional, AUTOSAR SecOC style): with a key, frames that have a MAC signal
carry HMAC-SHA256(key, ID low, ID high, data bytes 0..6 with the MAC bits zero) truncated
to the MAC width; the freshness value is inside the authenticated bytes.
"""
from __future__ import annotations

import hashlib
import hmac
import math
import os
import secrets
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import can
import cantools
from cantools.database.utils import start_bit
from crccheck.crc import Crc8SaeJ1850

from dbw_can_bridge.protocol import COUNTER_MODULUS
from dbw_can_bridge.resources import package_file

DBC_NAME = 'eco_dbw.dbc'
OWNED_SIGNALS = ('COUNTER', 'CRC', 'FRESHNESS_HI', 'MAC')  # filled by the codec
INTEGRITY_CRC8_COUNTER = 'crc8_counter'
INTEGRITY_NONE = 'none'
INTEGRITY_MODES = (INTEGRITY_CRC8_COUNTER, INTEGRITY_NONE)
FRAME_LENGTH = 8
MIN_KEY_BYTES = 16


class AuthKeyError(ValueError):
    """The authentication key file is missing, unreadable or too short."""


def load_auth_key(path: str | Path) -> bytes:
    """The shared key from a file: hex text (32+ hex digits) or raw bytes (16+)."""
    try:
        raw = Path(path).read_bytes()
    except OSError as err:
        raise AuthKeyError(f'authentication key file {path}: {err.strerror or err}') from None
    text = raw.strip()
    try:
        key = bytes.fromhex(text.decode('ascii'))
    except (UnicodeDecodeError, ValueError):
        key = raw
    if len(key) < MIN_KEY_BYTES:
        raise AuthKeyError(f'authentication key file {path}: {len(key)} bytes, need at '
                           f'least {MIN_KEY_BYTES} (e.g. 32 hex digits)')
    return key


def create_auth_key_file(path: str | Path, nbytes: int = 32) -> Path:
    """Write a fresh random key (hex text, as `load_auth_key` reads it) to a new file.

    The file is created with mode 0600 in the same call that creates it (O_CREAT|O_EXCL), so
    it is never readable by others, not even between creation and a chmod; an existing file
    is never overwritten (FileExistsError), so a key cannot be swapped under a running peer.
    """
    if nbytes < MIN_KEY_BYTES:
        raise ValueError(f'an authentication key needs at least {MIN_KEY_BYTES} bytes')
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, 'w') as out:
        out.write(secrets.token_hex(nbytes) + '\n')
    return path


class EncodeError(ValueError):
    """A frame cannot be encoded; the message names the frame, the signal and why."""


class RejectReason(Enum):
    UNKNOWN_ID = 'unknown_id'
    BAD_DLC = 'bad_dlc'
    BAD_CRC = 'bad_crc'
    BAD_COUNTER = 'bad_counter'  # a skip: frames lost, or a second sender
    COUNTER_CONFLICT = 'counter_conflict'  # a repeat or a stale value: a second stream
    BAD_MAC = 'bad_mac'
    DECODE_ERROR = 'decode_error'


@dataclass(frozen=True)
class Decoded:
    name: str
    frame_id: int
    signals: dict
    counter: int
    timestamp: float = 0.0


@dataclass(frozen=True)
class Rejected:
    frame_id: int
    reason: RejectReason
    detail: str
    name: str = ''


def _crc8_table(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


# crccheck's CRC-8 SAE J1850 is the definition; its bitwise loop costs ~25 us a frame, so
# the same parameters drive a byte table (tests check it against crccheck on random data).
_J1850 = Crc8SaeJ1850
if _J1850.reflect_input() or _J1850.reflect_output() or _J1850.width() != 8:
    raise ImportError('crccheck Crc8SaeJ1850 is not the non-reflected 8-bit CRC this table needs')
_J1850_TABLE = _crc8_table(_J1850.poly())
_J1850_INIT = _J1850.initvalue()
_J1850_XOROUT = _J1850.xor_output()


def crc8_sae_j1850(data: bytes) -> int:
    """CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF); check value 0x4B for b'123456789'."""
    crc = _J1850_INIT
    table = _J1850_TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ _J1850_XOROUT


def compute_crc(frame_id: int, data: bytes) -> int:
    """The CRC byte of a frame: over ID low byte, ID high byte, then data bytes 0..6."""
    return crc8_sae_j1850(bytes((frame_id & 0xFF, (frame_id >> 8) & 0xFF)) + bytes(data[:7]))


def default_dbc_path() -> Path:
    """The package's DBC: next to the sources in a tree, else in the installed share dir."""
    return package_file('dbc', DBC_NAME)


class RollingCounter:
    """A sender's rolling counter: 0, 1, ..., modulus - 1, 0, ... (4 bits by default)."""

    def __init__(self, start: int = 0, modulus: int = COUNTER_MODULUS):
        self.modulus = modulus
        self._next = start % modulus

    @property
    def value(self) -> int:
        """The counter the next frame will carry."""
        return self._next

    def next(self) -> int:
        current = self._next
        self._next = (current + 1) % self.modulus
        return current

    def continue_after(self, seen: int) -> None:
        """Continue another sender's sequence on a shared ID (e.g. SYSTEM_CMD)."""
        self._next = (seen + 1) % self.modulus


class CounterCheck:
    """A receiver's per-ID counter check: each frame must carry the previous counter + 1.

    The first frame of an ID, and the first after a silence longer than `resync_after_s`
    (one value, or one per frame ID), is accepted as is: a sender that restarts after a
    timeout starts a new sequence. A rejected counter still becomes the reference, so one
    lost frame costs one rejection, not a stream of them. A frame that failed its CRC
    carried a counter the receiver could not read, so `lost(frame_id)` lets the next
    frame skip that many values without a second rejection for the same fault.

    A repeated value, or (with a freshness value longer than 4 bits) one behind the last,
    is a COUNTER_CONFLICT: one sender never repeats itself, so a second stream (injected
    or replayed frames) is on the ID. A value too far ahead is a skip (BAD_COUNTER).
    """

    def __init__(self, resync_after_s: float | Mapping[int, float] | None = None):
        self._resync = resync_after_s
        self._last: dict[int, tuple[int, float | None]] = {}
        self._lost: dict[int, int] = {}

    def _resync_after(self, frame_id: int) -> float | None:
        if isinstance(self._resync, Mapping):
            return self._resync.get(frame_id)
        return self._resync

    def check(self, frame_id: int, counter: int, now: float | None = None,
              modulus: int = COUNTER_MODULUS) -> tuple[RejectReason, str] | None:
        """None when the counter is the expected one, else (reason, why)."""
        previous = self._last.get(frame_id)
        self._last[frame_id] = (counter, now)
        lost = self._lost.pop(frame_id, 0)
        if previous is None:
            return None
        last, seen_at = previous
        window = self._resync_after(frame_id)
        if window is not None and now is not None and seen_at is not None \
                and now - seen_at > window:
            return None
        expected = (last + 1) % modulus
        ahead = (counter - expected) % modulus
        if ahead <= min(lost, modulus - 2):
            return None
        if counter == last:
            return RejectReason.COUNTER_CONFLICT, f'counter {counter} repeated'
        if modulus > COUNTER_MODULUS and ahead >= modulus // 2:
            return RejectReason.COUNTER_CONFLICT, (f'freshness {counter} is stale (last '
                                                   f'{last})')
        return RejectReason.BAD_COUNTER, f'counter {counter} skipped (expected {expected})'

    def lost(self, frame_id: int) -> None:
        """A frame of this ID was received but unreadable (bad CRC)."""
        self._lost[frame_id] = self._lost.get(frame_id, 0) + 1

    def last(self, frame_id: int) -> int | None:
        seen = self._last.get(frame_id)
        return seen[0] if seen else None

    def reset(self, frame_id: int | None = None) -> None:
        if frame_id is None:
            self._last.clear()
            self._lost.clear()
        else:
            self._last.pop(frame_id, None)
            self._lost.pop(frame_id, None)


@dataclass(frozen=True)
class _Field:
    name: str
    little_endian: bool  # Intel: bits of int.from_bytes(data, 'little'), else Motorola
    shift: int           # of the signal's least significant bit in that word
    mask: int
    signed: bool
    raw_min: int         # the raw values the field's bits hold (two's complement if signed)
    raw_max: int
    to_raw: object       # cantools' own conversion (scaling, rounding) of this signal
    to_scaled: object


class _Layout:
    """A frame's signals as shifts and masks of one 64-bit word, for the frames the bench
    sends at 10-100 Hz. cantools stays the definition: the fields come from its parsed
    signals and conversions, and the packing is tested byte for byte against
    `Message.encode`/`decode` on random values of every frame of every profile
    (test_codec.py). Measured (timeit, 5 × 50,000 calls, THROTTLE_CMD and VEHICLE_STATE,
    medians): pack 1.8-2.1 µs against cantools' encode(strict=False) 3.2-3.6 µs, unpack
    1.4-1.6 µs against decode 2.4-2.6 µs (docs/benchmarks/dbw_can_bridge.md). Frames with
    multiplexed, float or container signals keep cantools' path (`for_message` is None)."""

    def __init__(self, message: cantools.database.Message):
        fields = []
        bits = 8 * message.length
        for sig in message.signals:
            little = sig.byte_order == 'little_endian'
            shift = sig.start if little else bits - start_bit(sig) - sig.length
            mask = (1 << sig.length) - 1
            raw_min, raw_max = (-(mask >> 1) - 1, mask >> 1) if sig.is_signed else (0, mask)
            fields.append(_Field(sig.name, little, shift, mask, sig.is_signed, raw_min,
                                 raw_max, sig.conversion.numeric_scaled_to_raw,
                                 sig.conversion.raw_to_scaled))
        self.fields = tuple(fields)
        self.length = message.length

    @classmethod
    def for_message(cls, message) -> _Layout | None:
        if message.is_multiplexed() or message.is_container or any(
                s.conversion.is_float or s.is_float for s in message.signals):
            return None
        return cls(message)

    def pack(self, values: Mapping) -> bytes:
        little = big = 0
        for f in self.fields:
            raw = f.to_raw(values[f.name])
            if not f.raw_min <= raw <= f.raw_max:
                raise ValueError(f'{f.name}: raw value {raw} does not fit its '
                                 f'{f.mask.bit_length()} bits')
            if f.little_endian:
                little |= (raw & f.mask) << f.shift
            else:
                big |= (raw & f.mask) << f.shift
        n = self.length
        return (little | int.from_bytes(big.to_bytes(n, 'big'), 'little')).to_bytes(n, 'little')

    def unpack(self, data: bytes) -> dict:
        little = int.from_bytes(data, 'little')
        big = int.from_bytes(data, 'big')
        out = {}
        for f in self.fields:
            raw = ((little if f.little_endian else big) >> f.shift) & f.mask
            if raw > f.raw_max:     # signed: the upper half of the bits is negative
                raw -= f.mask + 1
            out[f.name] = f.to_scaled(raw, False)
        return out


@dataclass(frozen=True)
class _Frame:
    message: cantools.database.Message
    limits: dict = field(default_factory=dict)  # signal -> (min, max, half LSB)
    modulus: int = 0  # counter modulus, 0 without a counter
    defined_mask: bytes = bytes(FRAME_LENGTH)  # bits some signal uses
    mac: tuple[int, int] | None = None  # (start bit, length) of the MAC signal
    layout: _Layout | None = None  # the fast packing; None: cantools' generic path


def _signal_mask(message) -> bytes:
    mask = bytearray(FRAME_LENGTH)
    for sig in message.signals:
        probe = {s.name: 0 for s in message.signals}
        probe[sig.name] = -1 if sig.is_signed else (1 << sig.length) - 1
        data = message.encode(probe, scaling=False, strict=False, padding=False)
        for i, byte in enumerate(data):
            mask[i] |= byte
    return bytes(mask)


# A DBC parsed and checked once per file version and integrity mode: the frames are never
# changed after parsing, so codecs share them (a lockstep sweep makes three codecs a run,
# and parsing one DBC took ~15 ms). A changed file (size or mtime) is parsed anew.
_PARSED: dict[tuple, tuple] = {}


def _parse_dbc(dbc_path: Path, integrity: str):
    try:
        st = dbc_path.stat()
        key = (str(dbc_path.resolve()), st.st_mtime_ns, st.st_size, integrity)
    except OSError:
        key = None  # let cantools report the missing file
    if key is not None and key in _PARSED:
        return _PARSED[key]
    db = cantools.database.load_file(str(dbc_path), strict=True)
    by_name: dict[str, _Frame] = {}
    by_id: dict[int, _Frame] = {}
    checked = integrity == INTEGRITY_CRC8_COUNTER
    for message in db.messages:
        missing = [s for s in OWNED_SIGNALS[:2] if s not in message.signal_tree]
        if (checked and missing) or message.length != FRAME_LENGTH \
                or message.is_extended_frame:
            raise ValueError(f'{dbc_path}: frame {message.name} must be an 8-byte '
                             f'11-bit frame' + (f' with COUNTER and CRC (missing '
                                                f'{missing})' if checked else ''))
        limits = {}
        for sig in message.signals:
            lo = sig.minimum if sig.minimum is not None else -math.inf
            hi = sig.maximum if sig.maximum is not None else math.inf
            limits[sig.name] = (lo, hi, abs(sig.scale) / 2)
        modulus = 0
        if checked:
            fresh = message.get_signal_by_name('FRESHNESS_HI') \
                if 'FRESHNESS_HI' in message.signal_tree else None
            modulus = COUNTER_MODULUS << (fresh.length if fresh else 0)
        mac = None
        if 'MAC' in message.signal_tree:
            sig = message.get_signal_by_name('MAC')
            mac = (sig.start, sig.length)
        frame = _Frame(message, limits, modulus, _signal_mask(message), mac,
                       _Layout.for_message(message))
        by_name[message.name] = frame
        by_id[message.frame_id] = frame
    parsed = (db, by_name, by_id)
    if key is not None:
        _PARSED[key] = parsed
    return parsed


class DbwCodec:
    """Encode and check DBW frames against a profile's DBC.

    integrity: 'crc8_counter' (every frame has COUNTER and CRC) or 'none' (no counter or
    checksum; bits no signal defines must be 0). auth_key: with a key, frames that have a
    MAC signal are authenticated (`encode` fills the MAC, `decode` rejects a wrong one).
    """

    def __init__(self, dbc_path: str | Path | None = None,
                 integrity: str = INTEGRITY_CRC8_COUNTER, auth_key: bytes | None = None):
        if integrity not in INTEGRITY_MODES:
            raise ValueError(f'integrity {integrity!r}; known: {", ".join(INTEGRITY_MODES)}')
        self.dbc_path = Path(dbc_path) if dbc_path is not None else default_dbc_path()
        self.integrity = integrity
        self.auth_key = auth_key
        self.db, self._by_name, self._by_id = _parse_dbc(self.dbc_path, integrity)

    @property
    def frame_names(self) -> list[str]:
        return list(self._by_name)

    @property
    def checked(self) -> bool:
        """Frames carry a counter and a CRC."""
        return self.integrity == INTEGRITY_CRC8_COUNTER

    def frame_id(self, frame_name: str) -> int:
        return self._frame(frame_name).message.frame_id

    def frame_name(self, frame_id: int) -> str | None:
        frame = self._by_id.get(frame_id)
        return frame.message.name if frame else None

    def counter_modulus(self, frame_name: str) -> int:
        """How many counter values the frame's counter (and freshness) has; 0: none."""
        return self._frame(frame_name).modulus

    def new_counter(self, frame_name: str, start: int = 0) -> RollingCounter:
        """A sender's counter for this frame (4-bit or the longer freshness value)."""
        return RollingCounter(start, self._frame(frame_name).modulus or COUNTER_MODULUS)

    def authenticated(self, frame_name: str) -> bool:
        return self.auth_key is not None and self._frame(frame_name).mac is not None

    def signal_names(self, frame_name: str) -> list[str]:
        """The signals a caller sets (COUNTER, CRC, FRESHNESS_HI and MAC are the codec's)."""
        return [s.name for s in self._frame(frame_name).message.signals
                if s.name not in OWNED_SIGNALS]

    def period_s(self, frame_name: str) -> float | None:
        cycle = self._frame(frame_name).message.cycle_time
        return cycle / 1000.0 if cycle else None

    def signal_range(self, frame_name: str, signal: str) -> tuple[float, float]:
        lo, hi, _ = self._frame(frame_name).limits[signal]
        return lo, hi

    def _frame(self, frame_name: str) -> _Frame:
        try:
            return self._by_name[frame_name]
        except KeyError:
            raise EncodeError(f'unknown frame {frame_name!r}; known: '
                              f'{", ".join(self._by_name)}') from None

    def _mac(self, frame: _Frame, data: bytes) -> int:
        start, length = frame.mac
        zeroed = int.from_bytes(data[:7], 'little') & ~(((1 << length) - 1) << start)
        fid = frame.message.frame_id
        body = bytes((fid & 0xFF, (fid >> 8) & 0xFF)) + zeroed.to_bytes(7, 'little')
        digest = hmac.new(self.auth_key, body, hashlib.sha256).digest()
        return int.from_bytes(digest[:8], 'little') & ((1 << length) - 1)

    def mac_valid(self, frame_id: int, data: bytes) -> bool:
        """The frame's MAC is the one our key gives (the authentication check of `decode`;
        the attack tests replace it to show what a receiver that ignores the MAC lets in)."""
        frame = self._by_id[frame_id]
        start, length = frame.mac
        carried = (int.from_bytes(data[:7], 'little') >> start) & ((1 << length) - 1)
        return hmac.compare_digest(carried.to_bytes(4, 'little'),
                                   self._mac(frame, data).to_bytes(4, 'little'))

    def encode(self, frame_name: str, signals: Mapping, counter: int | None = 0,
               timestamp: float = 0.0) -> can.Message:
        """A complete frame with COUNTER (and FRESHNESS_HI), MAC and CRC. Unset signals are 0.

        Without a counter in the profile, `counter` is ignored.
        """
        frame = self._frame(frame_name)
        values: dict = {name: 0 for name in frame.limits}
        if frame.modulus:
            if isinstance(counter, bool) or not isinstance(counter, int) \
                    or not 0 <= counter < frame.modulus:
                raise EncodeError(f'{frame_name}: counter {counter!r} is not an integer '
                                  f'0..{frame.modulus - 1}')
        for name, value in signals.items():
            if name in OWNED_SIGNALS:
                raise EncodeError(f'{frame_name}.{name} is set by the codec, not the caller')
            if name not in frame.limits:
                raise EncodeError(f'{frame_name} has no signal {name!r}; signals: '
                                  f'{", ".join(self.signal_names(frame_name))}')
            if isinstance(value, bool):
                value = int(value)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise EncodeError(f'{frame_name}.{name} = {value!r} is not a finite number')
            lo, hi, _ = frame.limits[name]
            if not lo <= value <= hi:
                raise EncodeError(f'{frame_name}.{name} = {value} is outside [{lo}, {hi}]')
            values[name] = value
        if frame.modulus:
            values['COUNTER'] = counter % COUNTER_MODULUS
            if 'FRESHNESS_HI' in values:
                values['FRESHNESS_HI'] = counter // COUNTER_MODULUS
        try:
            # strict=False: the loop above has checked every value against the DBC's
            # minimum/maximum (frame.limits), which is all strict=True checks again; it was
            # a third of the encode time, and the lockstep encodes ~15,000 frames a run.
            data = bytearray(frame.layout.pack(values) if frame.layout is not None
                             else frame.message.encode(values, strict=False))
        except (cantools.database.EncodeError, ValueError, KeyError) as err:
            raise EncodeError(f'{frame_name}: {err}') from err
        if frame.mac is not None and self.auth_key is not None:
            start, length = frame.mac
            word = int.from_bytes(data[:7], 'little') | (self._mac(frame, data) << start)
            data[:7] = word.to_bytes(7, 'little')
        if frame.modulus:
            data[7] = compute_crc(frame.message.frame_id, data)
        return can.Message(arbitration_id=frame.message.frame_id, data=bytes(data),
                           is_extended_id=False, dlc=FRAME_LENGTH, timestamp=timestamp)

    def decode(self, msg: can.Message, counter_check: CounterCheck | None = None,
               now: float | None = None) -> Decoded | Rejected:
        """Check and decode a received frame; never raises."""
        frame_id = msg.arbitration_id
        if msg.is_extended_id or msg.is_error_frame:
            return Rejected(frame_id, RejectReason.UNKNOWN_ID,
                            'extended-ID or error frame is not part of the DBW interface')
        frame = self._by_id.get(frame_id)
        if frame is None:
            return Rejected(frame_id, RejectReason.UNKNOWN_ID, f'ID 0x{frame_id:X} is not in the DBC')
        name = frame.message.name
        data = bytes(msg.data)
        if msg.is_remote_frame or msg.dlc != FRAME_LENGTH or len(data) != FRAME_LENGTH:
            return Rejected(frame_id, RejectReason.BAD_DLC,
                            f'{name}: DLC {msg.dlc} with {len(data)} data bytes'
                            f'{" (remote frame)" if msg.is_remote_frame else ""}, expected 8', name)
        if frame.modulus:
            crc = compute_crc(frame_id, data)
            if crc != data[7]:
                if counter_check is not None:
                    counter_check.lost(frame_id)
                return Rejected(frame_id, RejectReason.BAD_CRC,
                                f'{name}: CRC 0x{data[7]:02X}, computed 0x{crc:02X}', name)
        else:
            stray = [i for i, (b, m) in enumerate(zip(data, frame.defined_mask, strict=True)) if b & ~m]
            if stray:
                return Rejected(frame_id, RejectReason.DECODE_ERROR,
                                f'{name}: undefined bits set in byte {stray[0]}', name)
        if frame.mac is not None and self.auth_key is not None \
                and not self.mac_valid(frame_id, data):
            return Rejected(frame_id, RejectReason.BAD_MAC, f'{name}: MAC mismatch', name)
        try:
            values = frame.layout.unpack(data) if frame.layout is not None else \
                frame.message.decode(data, decode_choices=False, scaling=True)
        except (cantools.database.DecodeError, ValueError) as err:
            return Rejected(frame_id, RejectReason.DECODE_ERROR, f'{name}: {err}', name)
        counter = -1
        if frame.modulus:
            counter = int(values.pop('COUNTER')) + COUNTER_MODULUS * int(
                values.pop('FRESHNESS_HI', 0))
            values.pop('CRC')
        values.pop('MAC', None)
        when = msg.timestamp if now is None else now
        if counter_check is not None and frame.modulus:
            problem = counter_check.check(frame_id, counter, when, frame.modulus)
            if problem:
                return Rejected(frame_id, problem[0], f'{name}: {problem[1]}', name)
        for sig, value in values.items():
            lo, hi, half_lsb = frame.limits[sig]
            if not lo - half_lsb <= value <= hi + half_lsb:
                return Rejected(frame_id, RejectReason.DECODE_ERROR,
                                f'{name}.{sig} = {value} is outside [{lo}, {hi}]', name)
        return Decoded(name, frame_id, values, counter, when)
