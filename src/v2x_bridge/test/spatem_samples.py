"""Documents and SPATEMs for the v2x_bridge tests: hand-built eco_spat/1 documents, and raw
SPATEMs built field by field with pycrate (`SPATEM.set_val` / `to_uper`), so a test can send
what encode_spatem never would (absent or unknown timing, status bits, other headers).

Loaded by path, as the tests run with --import-mode=importlib (no package to import from):
    _spec = importlib.util.spec_from_file_location('spatem_samples', HERE / 'spatem_samples.py')
"""
from __future__ import annotations

import calendar

from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from pycrate_asn1dir import ITS_IS
from v2x_bridge.utc_time import to_message_time, to_time_mark

STATION = 42
SENDER = '192.0.2.7:4400'
STOP_LINE = 160.0
# a real date, not the lockstep's 1970: the year and hour placement then matter
T0 = float(calendar.timegm((2025, 5, 20, 14, 25, 12, 0, 0, 0)))
SPATEM = ITS_IS.SPATEM_PDU_Descriptions.SPATEM
STATUS_BITS = 16


def event(state, start, min_end, max_end=None, likely=None) -> SignalEvent:
    max_end = min_end if max_end is None else max_end
    return SignalEvent(state, start, min_end, max_end, min_end if likely is None else likely)


def red_green_document(stamp: float = T0, revision: int = 0, intersection_id: int = 1,
                       group_id: int = 1) -> SpatDocument:
    """One group: a red since 5 s with an actuated end in [10, 16] s, then a green."""
    return SpatDocument(intersection_id, revision, stamp, STOP_LINE, (SignalGroup(group_id, (
        event('red', T0 - 5.0, T0 + 10.0, T0 + 16.0, T0 + 12.0),
        event('green', T0 + 16.0, T0 + 40.0),
        event('yellow', T0 + 40.0, T0 + 43.2))),))


def every_state_document(stamp: float = T0) -> SpatDocument:
    """Two groups, every bench state once, times off the tenths grid, a flashing phase that
    began ten minutes before the message and a dark one whose end is uncertain by 10 min."""
    g1 = SignalGroup(1, (
        event('red', T0 - 20.03, T0 + 4.51, T0 + 9.87, T0 + 6.02),
        event('green', T0 + 9.87, T0 + 30.04, T0 + 35.0, T0 + 33.33),
        event('yellow', T0 + 35.0, T0 + 38.2)))
    g2 = SignalGroup(7, (
        event('flashing_yellow', T0 - 600.0, T0 + 60.0, T0 + 120.0, T0 + 90.0),
        event('flashing_red', T0 + 120.0, T0 + 180.0),
        event('dark', T0 + 180.0, T0 + 240.0, T0 + 900.0, T0 + 300.0)))
    return SpatDocument(1, 5, stamp, STOP_LINE, (g1, g2))


def raw_timing(message_t: float, start=None, min_end=None, max_end=None, likely=None,
               marks: dict | None = None) -> dict:
    """A TimeChangeDetails from POSIX times (None: absent) and raw TimeMarks (`marks`,
    which win: 36000, 36001, or an absent field the standard requires)."""
    timing = {}
    for name, t in (('startTime', start), ('minEndTime', min_end), ('maxEndTime', max_end),
                    ('likelyTime', likely)):
        if t is not None:
            timing[name] = to_time_mark(t, message_t)
    timing.update(marks or {})
    return timing


def raw_intersection(message_t: float, states: list[dict], intersection_id: int = 1,
                     revision: int = 0, status_bits: tuple[str, ...] = (),
                     with_time: bool = True) -> dict:
    """An IntersectionState (pycrate's form). `status_bits`: named bits of the
    IntersectionStatusObject to set, placed by pycrate's own table of them (not the
    receiver's); `with_time` False leaves out moy and timeStamp."""
    named = ITS_IS.DSRC.IntersectionStatusObject._cont  # name -> bit, 0 the first sent
    status = 0
    for name in status_bits:
        status |= 1 << (STATUS_BITS - 1 - named[name])
    isect = {'id': {'id': intersection_id}, 'revision': revision,
             'status': (status, STATUS_BITS), 'states': states}
    if with_time:
        stamp = to_message_time(message_t)
        isect['moy'], isect['timeStamp'] = stamp.moy, stamp.dsecond
    return isect


def movement(group_id: int, *events: tuple[str, dict | None]) -> dict:
    """A MovementState: (MovementPhaseState, timing or None for no timing) per event."""
    return {'signalGroup': group_id, 'state-time-speed': [
        {'eventState': phase, **({'timing': timing} if timing is not None else {})}
        for phase, timing in events]}


def raw_spatem(intersections: list[dict], station_id: int = STATION, message_id: int = 4,
               protocol_version: int = 2, spat_minute: int | None = None) -> bytes:
    """UPER bytes of a SPATEM built from pycrate values."""
    spat = {'intersections': intersections}
    if spat_minute is not None:
        spat['timeStamp'] = spat_minute
    SPATEM.set_val({'header': {'protocolVersion': protocol_version, 'messageID': message_id,
                               'stationID': station_id}, 'spat': spat})
    return SPATEM.to_uper()


def simple_spatem(message_t: float = T0, **isect) -> bytes:
    """A valid one-group SPATEM (red now, green next) with IntersectionState overrides."""
    states = isect.pop('states', None) or [movement(1, (
        'stop-And-Remain', raw_timing(message_t, T0 - 5.0, T0 + 10.0, T0 + 16.0, T0 + 12.0)),
        ('protected-Movement-Allowed', raw_timing(message_t, T0 + 16.0, T0 + 40.0,
                                                  T0 + 40.0, T0 + 40.0)))]
    return raw_spatem([raw_intersection(message_t, states, **isect)])
