"""Every datagram the receiver refuses gives a counted, named rejection and never raises:
size, header, decoding, intersection, group, status, time, schedule and a second source;
the node's log lines are rate-limited per reason."""
from __future__ import annotations

import random

import pytest
from eco_common.spat_trust import SOURCE_CHANGED, STAMP_BACK
from v2x_bridge.receiver import (
    CLOCK_OFFSET,
    HELD,
    LOG_EVERY_S,
    OVERSIZED,
    Received,
    ReceiverConfig,
    V2xReceiver,
)
from v2x_bridge.spatem import (
    INVALID_SCHEDULE,
    PROTOCOL_VERSION_REJECTED,
    STATUS,
    TIME_FIELD,
    TRAILING,
    TRUNCATED,
    UNDECODABLE,
    UNUSABLE_STATUS,
    WRONG_INTERSECTION,
    WRONG_MESSAGE_ID,
    WRONG_SIGNAL_GROUP,
    encode_spatem,
)

from v2x_bridge import testing as samples

T0, SENDER, STOP_LINE = samples.T0, samples.SENDER, samples.STOP_LINE
movement, raw_timing = samples.movement, samples.raw_timing

VALID = encode_spatem(samples.red_green_document(), samples.STATION)
CAM_MESSAGE_ID = 2


def receiver(**config) -> V2xReceiver:
    config.setdefault('group_ids', (1,))
    return V2xReceiver(ReceiverConfig(1, STOP_LINE, **config))


def refused(data: bytes, rx: V2xReceiver | None = None, receive_t: float = T0 + 0.02,
            sender: str = SENDER) -> Received:
    """What the receiver makes of a datagram it must refuse, checked to be counted."""
    rx = rx or receiver()
    before = sum(rx.stats.rejected.values())
    got = rx.on_datagram(data, sender, receive_t)
    assert got.document is None, 'accepted what should be refused'
    assert got.reason and got.detail
    assert rx.stats.rejected[got.reason] >= 1
    assert sum(rx.stats.rejected.values()) == before + 1
    assert rx.last_rejection == got.text
    return got


def test_the_valid_datagram_is_accepted():
    got = receiver().on_datagram(VALID, SENDER, T0 + 0.02)
    assert got.text == 'accepted' and got.document.groups[0].id == 1


# ---- size and header ----------------------------------------------------------------------

@pytest.mark.parametrize('length', range(len(VALID)))
def test_every_truncation_is_truncated(length):
    assert refused(VALID[:length]).reason == TRUNCATED


def test_forwarder_header_with_nothing_after_it_is_truncated():
    got = refused(b'\xaa' * 4, receiver(payload_offset=4))
    assert got.reason == TRUNCATED and 'payload_offset' in got.detail


def test_forwarder_header_is_skipped():
    rx = receiver(payload_offset=4)
    assert rx.on_datagram(b'\xaa' * 4 + VALID, SENDER, T0 + 0.02).text == 'accepted'


def test_oversized_is_refused_before_decoding():
    rx = receiver()
    got = refused(VALID + bytes(2048 - len(VALID) + 1), rx)
    assert got.reason == OVERSIZED and '2049 bytes' in got.detail
    small = receiver(max_datagram_bytes=len(VALID) - 1)
    assert refused(VALID, small).reason == OVERSIZED


def test_cam_header_is_a_wrong_message_id():
    cam = bytes([2, CAM_MESSAGE_ID]) + (42).to_bytes(4, 'big') + bytes(40)
    got = refused(cam)
    assert got.reason == WRONG_MESSAGE_ID and 'id 2' in got.detail
    # a well-formed SPATEM body behind another message id is not read either
    assert refused(samples.raw_spatem([samples.raw_intersection(T0, [movement(1, (
        'stop-And-Remain', raw_timing(T0, T0 - 1.0, T0 + 5.0)))])],
        message_id=CAM_MESSAGE_ID)).reason == WRONG_MESSAGE_ID


@pytest.mark.parametrize('version', [0, 3, 255])
def test_unknown_protocol_version_is_refused(version):
    data = bytes([version]) + VALID[1:]
    assert refused(data).reason == PROTOCOL_VERSION_REJECTED


def test_protocol_version_1_is_read_like_2():
    rx = receiver()
    assert rx.on_datagram(bytes([1]) + VALID[1:], SENDER, T0 + 0.02).text == 'accepted'


def test_trailing_bytes_are_refused():
    got = refused(VALID + b'\x00')
    assert got.reason == TRAILING and '1 bytes' in got.detail
    assert refused(VALID + b'\x00' * 9).reason == TRAILING


def test_garbage_behind_a_valid_header_is_refused_by_name():
    rx = receiver()
    rng = random.Random(20251224)
    named = {TRUNCATED, UNDECODABLE, TRAILING, WRONG_INTERSECTION, WRONG_SIGNAL_GROUP,
             STATUS, TIME_FIELD, CLOCK_OFFSET, INVALID_SCHEDULE}
    for _ in range(400):
        garbage = VALID[:6] + rng.randbytes(rng.randrange(0, 200))
        got = rx.on_datagram(garbage, SENDER, T0 + 0.02)
        assert got.document is None and got.reason in named, got.text
    assert sum(rx.stats.rejected.values()) == rx.stats.datagrams == 400
    assert rx.stats.rejected[TRUNCATED] > 0 and rx.stats.rejected[UNDECODABLE] > 0


# ---- what the message says ----------------------------------------------------------------

def test_wrong_intersection_is_refused():
    got = refused(samples.simple_spatem(intersection_id=2))
    assert got.reason == WRONG_INTERSECTION and '[2]' in got.detail


def test_wrong_signal_group_is_refused():
    got = refused(VALID, receiver(group_ids=(1, 3)))
    assert got.reason == WRONG_SIGNAL_GROUP and '[3]' in got.detail
    assert refused(encode_spatem(samples.red_green_document(group_id=9), 42)).reason \
        == WRONG_SIGNAL_GROUP


@pytest.mark.parametrize('flag', UNUSABLE_STATUS)
def test_controller_status_that_makes_the_schedule_unusable_is_refused(flag):
    got = refused(samples.simple_spatem(status_bits=(flag,)))
    assert got.reason == STATUS and flag in got.detail


def test_controller_in_failure_mode_among_other_flags_is_refused():
    got = refused(samples.simple_spatem(status_bits=('fixedTimeOperation', 'failureMode')))
    assert got.reason == STATUS and got.detail.endswith('reports failureMode')


def test_informative_status_flags_do_not_refuse():
    data = samples.simple_spatem(status_bits=('fixedTimeOperation', 'preemptIsActive',
                                              'recentMAPmessageUpdate'))
    assert receiver().on_datagram(data, SENDER, T0 + 0.02).text == 'accepted'


def test_unavailable_dsecond_and_invalid_moy_are_time_field_rejections():
    intersection = samples.raw_intersection(T0, [movement(1, (
        'stop-And-Remain', raw_timing(T0, T0 - 1.0, T0 + 5.0)))])
    for field, value in (('timeStamp', 65535), ('timeStamp', 61000), ('moy', 527040)):
        data = samples.raw_spatem([{**intersection, field: value}])
        got = refused(data)
        assert got.reason == TIME_FIELD, (field, value, got.text)


def minute_only_spatem(message_t: float, revision: int = 1) -> bytes:
    """A SPATEM whose time is a minute (moy) without its DSecond (timeStamp)."""
    isect = samples.raw_intersection(message_t, [movement(1, (
        'stop-And-Remain', raw_timing(message_t, message_t - 1.0, message_t + 5.0)))],
        revision=revision)
    del isect['timeStamp']
    return samples.raw_spatem([isect])


def test_minute_only_message_time_of_this_minute_is_accepted():
    got = receiver().on_datagram(minute_only_spatem(T0), SENDER, T0 + 0.02)
    assert got.text == 'accepted'
    # stamped when it came: the minute's start would make it up to a minute old to every
    # consumer that judges SPaT by its age
    assert got.document.stamp == T0 + 0.02


@pytest.mark.parametrize('ahead_s', [90 * 86400.0, 120.0, -3600.0])
def test_minute_only_message_time_far_from_the_clock_is_refused_and_harmless(ahead_s):
    rx = receiver()
    assert rx.on_datagram(VALID, SENDER, T0 + 0.02).text == 'accepted'
    got = refused(minute_only_spatem(T0 + ahead_s), rx, receive_t=T0 + 0.05)
    assert got.reason == CLOCK_OFFSET and 'without timeStamp' in got.detail
    # the real stream goes on: a far stamp did not become the trust's last one
    later = encode_spatem(samples.red_green_document(T0 + 0.1, revision=2), 42)
    assert rx.on_datagram(later, SENDER, T0 + 0.12).text == 'accepted'


def test_schedule_that_breaks_eco_spat_rules_is_an_invalid_schedule():
    # the earliest end before the start: no document can say so
    got = refused(samples.simple_spatem(states=[movement(1, (
        'stop-And-Remain', raw_timing(T0, T0 + 10.0, T0 + 5.0, T0 + 20.0)))]))
    assert got.reason == INVALID_SCHEDULE and 'min_end' in got.detail


def test_an_older_datagram_is_refused_without_a_fault():
    rx = receiver()
    later = encode_spatem(samples.red_green_document(T0 + 0.5), 42)
    assert rx.on_datagram(later, SENDER, T0 + 0.52).text == 'accepted'
    assert refused(VALID, rx, receive_t=T0 + 0.53).reason == STAMP_BACK
    assert not rx.trust.fault(T0 + 0.53)


# ---- a second source ---------------------------------------------------------------------

def stream(station: int, start: float, n: int):
    """(datagram, receive time) of n documents 0.1 s apart from one station."""
    for k in range(n):
        stamp = start + k * 0.1
        yield encode_spatem(samples.red_green_document(stamp), station), stamp + 0.01


def test_second_station_for_the_same_intersection_is_a_source_fault():
    clear_after_s = 2.0
    rx = receiver(clear_after_s=clear_after_s)
    assert [rx.on_datagram(d, SENDER, t).text for d, t in stream(42, T0, 5)] == \
        ['accepted'] * 5
    # station 43 interleaves with 42: every change of station is a fault
    mixed = sorted((m for pair in zip(stream(43, T0 + 0.5, 10), stream(42, T0 + 0.55, 10),
                                      strict=True) for m in pair), key=lambda m: m[1])
    reasons = [rx.on_datagram(d, SENDER, t).reason for d, t in mixed]
    assert reasons == [SOURCE_CHANGED] * 20
    last_fault = mixed[-1][1]
    # 43 is gone: 42's documents are consistent again (the last one, 42's, is the
    # baseline) but held while the fault is in force, then followed
    results = [(t, rx.on_datagram(d, SENDER, t)) for d, t in stream(42, T0 + 1.6, 40)]
    in_force = [r.reason for t, r in results if t - last_fault < clear_after_s]
    cleared = [r.text for t, r in results if t - last_fault >= clear_after_s]
    assert in_force and set(in_force) == {HELD}
    assert cleared and set(cleared) == {'accepted'}
    assert results[-1][1].document.source == 'etsi_spatem station 42 from 192.0.2.7'
    assert rx.status(results[-1][0])['fault'] == ''
    assert rx.stats.rejected == {SOURCE_CHANGED: 20, HELD: len(in_force)}


def test_same_station_from_another_host_is_a_second_source():
    rx = receiver()
    assert rx.on_datagram(VALID, SENDER, T0 + 0.02).text == 'accepted'
    later = encode_spatem(samples.red_green_document(T0 + 0.1), samples.STATION)
    got = refused(later, rx, receive_t=T0 + 0.12, sender='198.51.100.9:4400')
    assert got.reason == SOURCE_CHANGED and '198.51.100.9' in got.detail


# ---- the node's log ----------------------------------------------------------------------

def test_log_line_is_one_per_reason_every_5_s_with_the_count_since():
    rx = receiver()
    lines = []
    for k in range(23):  # a truncated datagram every 0.5 s for 11 s
        now = T0 + k * 0.5
        got = rx.on_datagram(VALID[:10], SENDER, now)
        line = rx.log_line(got, now)
        if line:
            lines.append((now - T0, line))
    assert [t for t, _ in lines] == [0.0, 5.0, 10.0]
    assert lines[0][1].startswith('datagram rejected, truncated: ')
    assert 'more since' not in lines[0][1]
    # 9 went unlogged between each pair: the line says so
    assert lines[1][1].endswith('(9 more since the last report)')
    assert lines[2][1].endswith('(9 more since the last report)')
    assert LOG_EVERY_S == 5.0


def test_log_line_keeps_each_reason_apart_and_nothing_for_an_accepted_datagram():
    rx = receiver()
    truncated = rx.on_datagram(VALID[:3], SENDER, T0)
    assert rx.log_line(truncated, T0) is not None
    oversized = rx.on_datagram(bytes(4096), SENDER, T0 + 0.1)
    assert 'oversized' in rx.log_line(oversized, T0 + 0.1)
    assert rx.log_line(rx.on_datagram(VALID[:3], SENDER, T0 + 0.2), T0 + 0.2) is None
    accepted = rx.on_datagram(VALID, SENDER, T0 + 0.02)
    assert accepted.text == 'accepted' and rx.log_line(accepted, T0 + 0.3) is None
