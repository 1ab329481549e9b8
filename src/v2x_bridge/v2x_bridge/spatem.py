"""ETSI SPATEM (TS 103 301: ItsPduHeader + ISO TS 19091 SPAT) <-> eco_spat/1, ROS-free.

`encode_spatem` is the RSU emulator's (spat_sim) encoder; `decode_spatem` and
`intersection_document` are the receiver's. UPER through pycrate's compiled ETSI ITS
modules (pycrate_asn1dir.ITS_IS). Every rule of the mapping is here, once:
- `PHASE_STATES`, MovementPhaseState -> the bench's state, and the state each bench state
  is sent as;
- the times (v2x_bridge.utc_time): the document's stamp is the intersection's moy +
  timeStamp, each event's times are TimeMarks;
- an unknown or absent timing field becomes the widest bound the message allows, never an
  invented value: an absent startTime is the earliest the event can begin (the message
  time for the first event, the previous event's minEndTime after it); an unknown
  minEndTime is that start; an absent or unknown maxEndTime, or 36000, is an hour ahead
  (`INDEFINITE_S`); an absent likelyTime is the conservative end (the earliest end of a
  go state, the latest end of any other).
- `revision` is a MsgCount (0..127, it wraps): the encoder sends the bench's revision
  modulo 128; the receiver (v2x_bridge.receiver) unwraps it.
SPATEM carries no stop line (that is MAPEM's): the receiver takes it from its card.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

from eco_common.spat_codec import GO_STATES, SignalEvent, SignalGroup, SpatDocument

from v2x_bridge.utc_time import (
    INDEFINITE_S,
    TIME_MARK_UNKNOWN,
    TimeFieldError,
    decode_time_mark,
    from_message_time,
    to_message_time,
    to_time_mark,
)

SPATEM_MESSAGE_ID = 4             # ItsPduHeader.messageID 'spatem'
PROTOCOL_VERSIONS = (1, 2)        # TS 103 301 v1.x and v2.x encode SPATEM alike
PROTOCOL_VERSION = 2              # what the emulator sends
HEADER_BYTES = 6                  # protocolVersion, messageID (1 byte each), stationID (4)
MSG_COUNT_MODULO = 128            # MsgCount ::= INTEGER (0..127)
MAX_INTERSECTION_ID = 65535       # IntersectionID ::= INTEGER (0..65535)
MAX_SIGNAL_GROUP = 255            # SignalGroupID ::= INTEGER (0..255)
MAX_STATION_ID = 2 ** 32 - 1

# MovementPhaseState -> (the bench's state, sent for that state by the emulator).
# Protected and permissive green are both 'green' (eco_spat/1 has one go state); both
# clearance states are 'yellow'; pre-Movement (red-amber) is still 'red'; 'unavailable'
# says nothing about the right of way, so it is 'dark' (no go), like a dark signal.
PHASE_STATES: dict[str, tuple[str, bool]] = {
    'unavailable': ('dark', False),
    'dark': ('dark', True),
    'stop-Then-Proceed': ('flashing_red', True),
    'stop-And-Remain': ('red', True),
    'pre-Movement': ('red', False),
    'permissive-Movement-Allowed': ('green', False),
    'protected-Movement-Allowed': ('green', True),
    'permissive-clearance': ('yellow', False),
    'protected-clearance': ('yellow', True),
    'caution-Conflicting-Traffic': ('flashing_yellow', True),
}
BENCH_TO_PHASE = {bench: phase for phase, (bench, sent) in PHASE_STATES.items() if sent}

# IntersectionStatusObject bits that mean the schedule cannot be used
UNUSABLE_STATUS = ('failureFlash', 'failureMode', 'off', 'noValidSPATisAvailableAtThisTime')
_STATUS_BITS = ('manualControlIsEnabled', 'stopTimeIsActivated', 'failureFlash',
                'preemptIsActive', 'signalPriorityIsActive', 'fixedTimeOperation',
                'trafficDependentOperation', 'standbyOperation', 'failureMode', 'off',
                'recentMAPmessageUpdate', 'recentChangeInMAPassignedLanesIDsUsed',
                'noValidMAPisAvailableAtThisTime', 'noValidSPATisAvailableAtThisTime')

# Rejection reasons of a datagram (the first word of a RejectedDatagram's text).
TRUNCATED = 'truncated'
TRAILING = 'trailing_bytes'
WRONG_MESSAGE_ID = 'wrong_message_id'
PROTOCOL_VERSION_REJECTED = 'protocol_version'
UNDECODABLE = 'undecodable'
WRONG_INTERSECTION = 'wrong_intersection'
WRONG_SIGNAL_GROUP = 'wrong_signal_group'
STATUS = 'intersection_status'
TIME_FIELD = 'time_field'
INVALID_SCHEDULE = 'invalid_schedule'


class RejectedDatagram(ValueError):
    """A datagram that gives no document; `reason` is one of the names above."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f'{reason}: {detail}')
        self.reason = reason
        self.detail = detail


class Decoder:
    """What the receiver needs of a message format: `decode(bytes) -> Spatem`, raising only
    RejectedDatagram; `load()` does the costly set-up before the first datagram."""
    format = 'etsi_spatem'

    def load(self) -> None:
        _spatem_type()

    def decode(self, data: bytes) -> Spatem:
        return decode_spatem(data)


class EncodeError(ValueError):
    """A document SPATEM cannot carry (an id out of range, a time a TimeMark cannot place)."""


_lock = threading.Lock()  # pycrate's compiled types are module-level objects holding a value
_SPATEM = None


def _spatem_type():
    global _SPATEM
    if _SPATEM is None:
        from pycrate_asn1dir import ITS_IS  # ~0.1 s: only where SPATEM is used
        _SPATEM = ITS_IS.SPATEM_PDU_Descriptions.SPATEM
    return _SPATEM


# ---- the emulator's side ----------------------------------------------------------------

def spatem_value(doc: SpatDocument, station_id: int) -> dict:
    """The SPATEM value (pycrate's form) of a document."""
    if not 0 <= station_id <= MAX_STATION_ID:
        raise EncodeError(f'station id {station_id} is outside 0..{MAX_STATION_ID}')
    if not 0 <= doc.intersection_id <= MAX_INTERSECTION_ID:
        raise EncodeError(f'intersection id {doc.intersection_id} is outside '
                          f'0..{MAX_INTERSECTION_ID} (IntersectionID)')
    stamp = to_message_time(doc.stamp)
    message_t = from_message_time(stamp.moy, stamp.dsecond, doc.stamp)
    states = []
    for group in doc.groups:
        if not 0 <= group.id <= MAX_SIGNAL_GROUP:
            raise EncodeError(f'signal group {group.id} is outside 0..{MAX_SIGNAL_GROUP}')
        events = []
        for ev in group.events:
            try:
                timing = {'startTime': to_time_mark(ev.start, message_t),
                          'minEndTime': to_time_mark(ev.min_end, message_t),
                          'maxEndTime': to_time_mark(ev.max_end, message_t),
                          'likelyTime': to_time_mark(ev.likely_end, message_t)}
            except TimeFieldError as err:
                raise EncodeError(str(err)) from None
            events.append({'eventState': BENCH_TO_PHASE[ev.state], 'timing': timing})
        states.append({'signalGroup': group.id, 'state-time-speed': events})
    intersection = {'id': {'id': doc.intersection_id},
                    'revision': doc.revision % MSG_COUNT_MODULO,
                    'status': (0, 16), 'moy': stamp.moy, 'timeStamp': stamp.dsecond,
                    'states': states}
    return {'header': {'protocolVersion': PROTOCOL_VERSION, 'messageID': SPATEM_MESSAGE_ID,
                       'stationID': station_id},
            'spat': {'timeStamp': stamp.moy, 'intersections': [intersection]}}


def encode_spatem(doc: SpatDocument, station_id: int) -> bytes:
    """UPER-encoded SPATEM of one intersection's document."""
    value = spatem_value(doc, station_id)
    with _lock:
        spatem = _spatem_type()
        try:
            spatem.set_val(value)
            return spatem.to_uper()
        except Exception as err:  # pycrate's constraint errors have no common base class
            raise EncodeError(f'SPATEM encoding failed: {type(err).__name__}: {err}') from None


# ---- the receiver's side ----------------------------------------------------------------

@dataclass(frozen=True)
class Spatem:
    """A decoded SPATEM: its header and the intersections as pycrate values."""
    protocol_version: int
    station_id: int                  # -1: the format has none (J2735)
    intersections: tuple[dict, ...]
    minute: int | None = None        # the SPAT's own timeStamp (MinuteOfTheYear)


def peek_header(data: bytes) -> tuple[int, int, int]:
    """(protocolVersion, messageID, stationID) from the fixed 6-byte UPER header, read
    before any decoding so a wrong message costs nothing."""
    if len(data) < HEADER_BYTES:
        raise RejectedDatagram(TRUNCATED, f'{len(data)} bytes, shorter than the '
                                          f'{HEADER_BYTES}-byte ITS PDU header')
    return data[0], data[1], int.from_bytes(data[2:6], 'big')


def decode_spatem(data: bytes) -> Spatem:
    """Decode one datagram; RejectedDatagram names why it gives nothing. Never raises
    anything else: whatever pycrate raises on a hostile input is `undecodable`."""
    version, message_id, _station = peek_header(data)
    if message_id != SPATEM_MESSAGE_ID:
        raise RejectedDatagram(WRONG_MESSAGE_ID, f'ITS message id {message_id}, SPATEM is '
                                                 f'{SPATEM_MESSAGE_ID}')
    if version not in PROTOCOL_VERSIONS:
        raise RejectedDatagram(PROTOCOL_VERSION_REJECTED, f'protocol version {version}, '
                               f'expected one of {PROTOCOL_VERSIONS}')
    from pycrate_core.charpy import Charpy, CharpyErr
    with _lock:
        spatem = _spatem_type()
        buffer = Charpy(bytes(data))
        try:
            spatem.from_uper(buffer)
            value = spatem.get_val()
        except CharpyErr as err:
            raise RejectedDatagram(TRUNCATED, f'the message ends early ({err})') from None
        except Exception as err:  # noqa: BLE001 - the boundary: no input may crash the node
            raise RejectedDatagram(UNDECODABLE, f'{type(err).__name__}: '
                                                f'{str(err)[:120]}') from None
        left = buffer.len_bit()
    if left >= 8:
        raise RejectedDatagram(TRAILING, f'{left // 8} bytes after the SPATEM')
    header = value['header']
    return Spatem(header['protocolVersion'], header['stationID'],
                  tuple(value['spat']['intersections']), value['spat'].get('timeStamp'))


def find_intersection(message: Spatem, intersection_id: int) -> dict:
    for isect in message.intersections:
        if isect['id']['id'] == intersection_id:
            return isect
    ids = [isect['id']['id'] for isect in message.intersections]
    raise RejectedDatagram(WRONG_INTERSECTION, f'intersection {intersection_id} is not in '
                                               f'the message (it has {ids})')


def status_flags(isect: dict) -> tuple[str, ...]:
    bits, length = isect['status']
    if isinstance(bits, (bytes, bytearray)):  # asn1tools' form (J2735): bytes, MSB first
        bits = int.from_bytes(bits, 'big') >> (len(bits) * 8 - length)
    return tuple(name for i, name in enumerate(_STATUS_BITS)
                 if i < length and (bits >> (length - 1 - i)) & 1)


def message_time(isect: dict, spat_minute: int | None, near: float) -> tuple[float | None,
                                                                            bool]:
    """(POSIX time, exact) of the intersection's moy + timeStamp. Without a timeStamp the
    minute alone places the TimeMarks' hour (exact False); without any minute (the SPAT's
    own timeStamp included), (None, False): the receiver's clock is all there is."""
    moy = isect.get('moy', spat_minute)
    if moy is None:
        return None, False
    exact = 'moy' in isect and 'timeStamp' in isect
    try:
        return from_message_time(moy, isect['timeStamp'] if exact else 0, near), exact
    except TimeFieldError as err:
        raise RejectedDatagram(TIME_FIELD, str(err)) from None


def _time(mark, message_t: float) -> float | None:
    if mark is None:
        return None
    try:
        return decode_time_mark(mark, message_t)
    except TimeFieldError as err:
        raise RejectedDatagram(TIME_FIELD, str(err)) from None


def _events(raw_events, message_t: float, shift: float) -> tuple[SignalEvent, ...]:
    events = []
    earliest = message_t  # when the first event may have begun, as far as the message says
    for raw in raw_events:
        phase = raw['eventState']
        state = PHASE_STATES[phase][0]
        timing = raw.get('timing') or {}
        start = _time(timing.get('startTime'), message_t)
        start = earliest if start is None else start
        if 'minEndTime' in timing and timing['minEndTime'] != TIME_MARK_UNKNOWN:
            min_end = _time(timing['minEndTime'], message_t)
            min_end = message_t + INDEFINITE_S if min_end is None else min_end
        else:
            min_end = start
        max_end = _time(timing.get('maxEndTime'), message_t)
        max_end = message_t + INDEFINITE_S if max_end is None else max_end
        max_end = max(max_end, min_end)
        likely = _time(timing.get('likelyTime'), message_t)
        if likely is None:
            likely = min_end if state in GO_STATES else max_end
        likely = min(max(likely, min_end), max_end)
        events.append(SignalEvent(state, start + shift, min_end + shift, max_end + shift,
                                  likely + shift))
        earliest = min_end
    return tuple(events)


def intersection_document(isect: dict, message_t: float, group_ids: tuple[int, ...],
                          stop_line: float, revision: int, shift: float = 0.0,
                          source: str = '', stamp: float | None = None) -> SpatDocument:
    """The eco_spat/1 document of one decoded intersection: its message time and events
    moved by `shift` (the receiver clock's offset), the groups `group_ids` (all when empty),
    the revision unwrapped by the caller. `stamp` replaces the moved message time where the
    message's own time is not exact (a minute only, or none: the receive time)."""
    wanted = {g['signalGroup']: g for g in isect.get('states', ())}
    ids = tuple(group_ids) if group_ids else tuple(sorted(wanted))
    missing = [g for g in ids if g not in wanted]
    if missing or not ids:
        raise RejectedDatagram(WRONG_SIGNAL_GROUP, f'signal group(s) {missing or "any"} not '
                               f'in intersection {isect["id"]["id"]} (it has '
                               f'{sorted(wanted)})')
    groups = tuple(SignalGroup(g, _events(wanted[g]['state-time-speed'], message_t, shift))
                   for g in ids)
    doc = SpatDocument(intersection_id=isect['id']['id'], revision=revision,
                       stamp=message_t + shift if stamp is None else stamp,
                       stop_line=stop_line, groups=groups,
                       source=source)
    return doc


def max_time_error(a: SpatDocument, b: SpatDocument) -> float:
    """The largest difference between the times of two documents of the same shape
    (math.inf when their shapes differ): the round-trip measure, against TimeMark's 0.1 s."""
    if (a.intersection_id, a.revision, a.stop_line) != (b.intersection_id, b.revision,
                                                        b.stop_line) \
            or [g.id for g in a.groups] != [g.id for g in b.groups]:
        return math.inf
    worst = abs(a.stamp - b.stamp)
    for ga, gb in zip(a.groups, b.groups, strict=True):
        if [e.state for e in ga.events] != [e.state for e in gb.events]:
            return math.inf
        for ea, eb in zip(ga.events, gb.events, strict=True):
            worst = max(worst, abs(ea.start - eb.start), abs(ea.min_end - eb.min_end),
                        abs(ea.max_end - eb.max_end), abs(ea.likely_end - eb.likely_end))
    return worst
