"""What the tests of v2x_bridge and of the packages above it share (no test runs here):

- documents and SPATEMs: hand-built eco_spat/1 documents, and raw SPATEMs built field by
  field with pycrate (`SPATEM.set_val` / `to_uper`), so a test can send what encode_spatem
  never would (absent or unknown timing, status bits, other headers);
- the independent decoder: asn1tools compiling ETSI's own ASN.1 source (fetched at set-up
  by tools/fetch-etsi-asn1), the gate that skips without it (or fails under make test), and
  the comparison with pycrate's decoding.

The pytest fixtures on these (etsi_asn1_dir, etsi_spatem) are the root conftest's.
"""
from __future__ import annotations

import calendar
import os
import sys
from pathlib import Path

from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from pycrate_asn1dir import ITS_IS

from v2x_bridge.spatem import decode_spatem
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


# ---- the independent decoder (asn1tools on ETSI's ASN.1) ------------------------------

ASN1_FILES = ('spatem_2_2_1.asn', 'dsrc_2_2_1.asn', 'cdd_2_2_1.asn')
# where `make test` (tools/fetch-etsi-asn1 $(VENV)/share/etsi-asn1) puts them
ASN1_DIR = Path(os.environ.get('ECO_ETSI_ASN1', Path(sys.prefix) / 'share' / 'etsi-asn1'))
REQUIRED_BY = 'ECO_REQUIRE_V2X_ASN1'


def asn1_problem() -> str | None:
    """Why the ETSI ASN.1 cannot be used here (None when every file is there). The root
    conftest's `etsi_asn1_dir` fixture skips on it, or fails under make test
    (ECO_REQUIRE_V2X_ASN1=1), as the optional groups do."""
    missing = [name for name in ASN1_FILES if not (ASN1_DIR / name).is_file()]
    if not missing:
        return None
    return (f'the ETSI ASN.1 is not in {ASN1_DIR} (missing {", ".join(missing)}): '
            'tools/fetch-etsi-asn1 or make setup-etsi-asn1 fetches it')


def compile_etsi_spatem():
    """asn1tools' SPATEM compiled from the ETSI source (check asn1_problem first)."""
    import asn1tools
    return asn1tools.compile_files([str(ASN1_DIR / name) for name in ASN1_FILES], 'uper')


def in_pycrates_form(value: dict) -> dict:
    """asn1tools' SPATEM value as pycrate gives it. The two differences, both of naming:
    the ETSI v2.2.1 CDD names the header's fields messageId and stationId (pycrate's
    compiled module: messageID, stationID), and asn1tools gives a BIT STRING as
    (bytes, bit count) where pycrate gives (int, bit count)."""
    header = value['header']
    intersections = [
        {**isect, 'status': (int.from_bytes(isect['status'][0], 'big')
                             >> (len(isect['status'][0]) * 8 - isect['status'][1]),
                             isect['status'][1])}
        for isect in value['spat']['intersections']]
    return {'header': {'protocolVersion': header['protocolVersion'],
                       'messageID': header['messageId'], 'stationID': header['stationId']},
            'spat': {**value['spat'], 'intersections': intersections}}


def pycrate_value(data: bytes) -> dict:
    spatem = ITS_IS.SPATEM_PDU_Descriptions.SPATEM
    spatem.from_uper(data)
    return spatem.get_val()


def assert_decoders_agree(etsi_spatem, data: bytes) -> None:
    independent = etsi_spatem.decode('SPATEM', data)
    expected = pycrate_value(data)
    assert in_pycrates_form(independent) == expected
    # the receiver's own view of it (decode_spatem) is the same message
    message = decode_spatem(data)
    assert (message.protocol_version, message.station_id, message.minute) == (
        independent['header']['protocolVersion'], independent['header']['stationId'],
        independent['spat'].get('timeStamp'))
    assert list(message.intersections) == expected['spat']['intersections']
    # and the independent encoder writes the same bits
    assert etsi_spatem.encode('SPATEM', independent) == data
