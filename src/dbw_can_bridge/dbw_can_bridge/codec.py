"""DBW frame codec: cantools for the signal layout, plus rolling counters and CRC-8.

Encoding is strict: an unknown frame or signal, a non-finite value or one outside the
DBC range raises EncodeError, so a sender can never put a silently clipped command on the
bus. Decoding never raises: it returns a Decoded frame or a Rejected one with a typed
reason, in the order a receiver must check them (ID, DLC, CRC, counter, signal ranges).

CRC: CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF) over the 11-bit ID as two bytes,
low byte first, followed by data bytes 0..6; the result is byte 7.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import can
import cantools
from crccheck.crc import Crc8SaeJ1850

from dbw_can_bridge.protocol import COUNTER_MODULUS
from dbw_can_bridge.resources import package_file

DBC_NAME = 'eco_dbw.dbc'
OWNED_SIGNALS = ('COUNTER', 'CRC')  # filled by the codec, never by the caller
FRAME_LENGTH = 8


class EncodeError(ValueError):
    """A frame cannot be encoded; the message names the frame, the signal and why."""


class RejectReason(Enum):
    UNKNOWN_ID = 'unknown_id'
    BAD_DLC = 'bad_dlc'
    BAD_CRC = 'bad_crc'
    BAD_COUNTER = 'bad_counter'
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
    """A sender's 4-bit rolling counter: 0, 1, ..., 15, 0, ..."""

    def __init__(self, start: int = 0):
        self._next = start % COUNTER_MODULUS

    @property
    def value(self) -> int:
        """The counter the next frame will carry."""
        return self._next

    def next(self) -> int:
        current = self._next
        self._next = (current + 1) % COUNTER_MODULUS
        return current

    def continue_after(self, seen: int) -> None:
        """Continue another sender's sequence on a shared ID (e.g. SYSTEM_CMD)."""
        self._next = (seen + 1) % COUNTER_MODULUS


class CounterCheck:
    """A receiver's per-ID counter check: each frame must carry the previous counter + 1.

    The first frame of an ID, and the first after a silence longer than `resync_after_s`
    (one value, or one per frame ID), is accepted as is: a sender that restarts after a
    timeout starts a new sequence. A rejected counter still becomes the reference, so one
    lost frame costs one rejection, not a stream of them. A frame that failed its CRC
    carried a counter the receiver could not read, so `lost(frame_id)` lets the next
    frame skip that many values without a second rejection for the same fault.
    """

    def __init__(self, resync_after_s: float | Mapping[int, float] | None = None):
        self._resync = resync_after_s
        self._last: dict[int, tuple[int, float | None]] = {}
        self._lost: dict[int, int] = {}

    def _resync_after(self, frame_id: int) -> float | None:
        if isinstance(self._resync, Mapping):
            return self._resync.get(frame_id)
        return self._resync

    def check(self, frame_id: int, counter: int, now: float | None = None) -> str | None:
        """None when the counter is the expected one, else why it is not."""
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
        expected = (last + 1) % COUNTER_MODULUS
        if (counter - expected) % COUNTER_MODULUS <= min(lost, COUNTER_MODULUS - 2):
            return None
        if counter == last:
            return f'counter {counter} repeated'
        return f'counter {counter} skipped (expected {expected})'

    def lost(self, frame_id: int) -> None:
        """A frame of this ID was received but unreadable (bad CRC)."""
        self._lost[frame_id] = self._lost.get(frame_id, 0) + 1

    def reset(self, frame_id: int | None = None) -> None:
        if frame_id is None:
            self._last.clear()
            self._lost.clear()
        else:
            self._last.pop(frame_id, None)
            self._lost.pop(frame_id, None)


@dataclass
class _Frame:
    message: cantools.database.Message
    limits: dict = field(default_factory=dict)  # signal -> (min, max, half LSB)


class DbwCodec:
    """Encode and check DBW frames against the project's DBC."""

    def __init__(self, dbc_path: str | Path | None = None):
        self.dbc_path = Path(dbc_path) if dbc_path is not None else default_dbc_path()
        self.db = cantools.database.load_file(str(self.dbc_path), strict=True)
        self._by_name: dict[str, _Frame] = {}
        self._by_id: dict[int, _Frame] = {}
        for message in self.db.messages:
            missing = [s for s in OWNED_SIGNALS if s not in message.signal_tree]
            if missing or message.length != FRAME_LENGTH or message.is_extended_frame:
                raise ValueError(f'{self.dbc_path}: frame {message.name} must be an 8-byte '
                                 f'11-bit frame with COUNTER and CRC (missing {missing})')
            limits = {}
            for sig in message.signals:
                lo = sig.minimum if sig.minimum is not None else -math.inf
                hi = sig.maximum if sig.maximum is not None else math.inf
                limits[sig.name] = (lo, hi, abs(sig.scale) / 2)
            frame = _Frame(message, limits)
            self._by_name[message.name] = frame
            self._by_id[message.frame_id] = frame

    @property
    def frame_names(self) -> list[str]:
        return list(self._by_name)

    def frame_id(self, frame_name: str) -> int:
        return self._frame(frame_name).message.frame_id

    def frame_name(self, frame_id: int) -> str | None:
        frame = self._by_id.get(frame_id)
        return frame.message.name if frame else None

    def signal_names(self, frame_name: str) -> list[str]:
        """The signals a caller sets (COUNTER and CRC are the codec's)."""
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

    def encode(self, frame_name: str, signals: Mapping, counter: int,
               timestamp: float = 0.0) -> can.Message:
        """A complete frame with COUNTER and CRC. Unset signals are 0."""
        frame = self._frame(frame_name)
        if isinstance(counter, bool) or not isinstance(counter, int) \
                or not 0 <= counter < COUNTER_MODULUS:
            raise EncodeError(f'{frame_name}: counter {counter!r} is not an integer 0..15')
        values: dict = {name: 0 for name in frame.limits}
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
        values['COUNTER'] = counter
        try:
            data = bytearray(frame.message.encode(values, strict=True))
        except (cantools.database.EncodeError, ValueError, KeyError) as err:
            raise EncodeError(f'{frame_name}: {err}') from err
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
        crc = compute_crc(frame_id, data)
        if crc != data[7]:
            if counter_check is not None:
                counter_check.lost(frame_id)
            return Rejected(frame_id, RejectReason.BAD_CRC,
                            f'{name}: CRC 0x{data[7]:02X}, computed 0x{crc:02X}', name)
        try:
            values = frame.message.decode(data, decode_choices=False, scaling=True)
        except (cantools.database.DecodeError, ValueError) as err:
            return Rejected(frame_id, RejectReason.DECODE_ERROR, f'{name}: {err}', name)
        counter = int(values.pop('COUNTER'))
        values.pop('CRC')
        when = msg.timestamp if now is None else now
        if counter_check is not None:
            problem = counter_check.check(frame_id, counter, when)
            if problem:
                return Rejected(frame_id, RejectReason.BAD_COUNTER, f'{name}: {problem}', name)
        for sig, value in values.items():
            lo, hi, half_lsb = frame.limits[sig]
            if not lo - half_lsb <= value <= hi + half_lsb:
                return Rejected(frame_id, RejectReason.DECODE_ERROR,
                                f'{name}.{sig} = {value} is outside [{lo}, {hi}]', name)
        return Decoded(name, frame_id, values, counter, when)
