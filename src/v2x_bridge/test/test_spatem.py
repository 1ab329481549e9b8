"""SPATEM <-> eco_spat/1: the phase-state table, the round trip, the bounds an unknown or
absent timing field becomes, the receiver clock's offset and the revision's wrap."""
from __future__ import annotations

from dataclasses import replace

import pytest
from eco_common.spat_codec import GO_STATES, STATES, SignalEvent, SignalGroup, SpatDocument
from eco_common.spat_trust import REVISION_BACK
from pycrate_asn1dir import ITS_IS
from v2x_bridge.receiver import CLOCK_OFFSET, HELD, ReceiverConfig, V2xReceiver
from v2x_bridge.rsu import shifted
from v2x_bridge.spatem import (
    BENCH_TO_PHASE,
    PHASE_STATES,
    EncodeError,
    decode_spatem,
    encode_spatem,
    find_intersection,
    intersection_document,
    max_time_error,
    message_time,
    status_flags,
)
from v2x_bridge.utc_time import INDEFINITE_S, TIME_MARK_INDEFINITE, TIME_MARK_UNKNOWN

from v2x_bridge import testing as samples

T0, SENDER, STOP_LINE = samples.T0, samples.SENDER, samples.STOP_LINE
event, movement, raw_timing = samples.event, samples.movement, samples.raw_timing

# TimeMark's resolution is 0.1 s (rounded to the nearest: 0.05 s), the message time's 1 ms
ROUND_TRIP_S = 0.05 + 0.001


def receiver(clock_mode='none', intersection_id=1, **config) -> V2xReceiver:
    return V2xReceiver(ReceiverConfig(intersection_id, STOP_LINE, clock_mode=clock_mode,
                                      **config))


def received_document(data: bytes, receive_t: float = T0 + 0.02, **config) -> SpatDocument:
    """The document a fresh receiver makes of one datagram (it must make one)."""
    got = receiver(**config).on_datagram(data, SENDER, receive_t)
    assert got.document is not None, got.text
    return got.document


def decoded_directly(data: bytes, near: float, intersection_id: int = 1) -> SpatDocument:
    """decode_spatem and intersection_document alone, without the receiver's checks."""
    message = decode_spatem(data)
    isect = find_intersection(message, intersection_id)
    message_t, exact = message_time(isect, message.minute, near)
    assert exact
    return intersection_document(isect, message_t, (), STOP_LINE, isect['revision'])




def same_times(a: SpatDocument, b: SpatDocument) -> float:
    """max_time_error, ignoring the source (the receiver names the station, the bench not)."""
    return max_time_error(replace(a, source=''), replace(b, source=''))


# ---- MovementPhaseState <-> the bench's states --------------------------------------------

def test_phase_states_cover_pycrates_movement_phase_state_exactly():
    standard = list(ITS_IS.DSRC.MovementPhaseState._cont)
    assert len(standard) == 10
    assert set(PHASE_STATES) == set(standard)
    assert {bench for bench, _sent in PHASE_STATES.values()} <= set(STATES)


def test_every_bench_state_is_sent_as_exactly_one_phase_state():
    sent = [bench for bench, is_sent in PHASE_STATES.values() if is_sent]
    assert sorted(sent) == sorted(STATES)
    for bench, phase in BENCH_TO_PHASE.items():
        assert PHASE_STATES[phase] == (bench, True)


@pytest.mark.parametrize('phase', list(ITS_IS.DSRC.MovementPhaseState._cont))
def test_every_movement_phase_state_decodes_to_its_bench_state(phase):
    data = samples.simple_spatem(states=[movement(1, (phase, raw_timing(
        T0, T0 - 2.0, T0 + 8.0, T0 + 9.0, T0 + 8.5)))])
    doc = received_document(data)
    assert doc.groups[0].events[0].state == PHASE_STATES[phase][0]


@pytest.mark.parametrize('state', STATES)
def test_every_bench_state_is_sent_as_its_phase_and_comes_back(state):
    doc = SpatDocument(1, 0, T0, STOP_LINE, (SignalGroup(1, (
        event(state, T0 - 1.0, T0 + 5.0, T0 + 7.0, T0 + 6.0),)),))
    data = encode_spatem(doc, samples.STATION)
    isect = decode_spatem(data).intersections[0]
    assert isect['states'][0]['state-time-speed'][0]['eventState'] == BENCH_TO_PHASE[state]
    assert received_document(data).groups[0].events[0].state == state


@pytest.mark.parametrize('flag', list(ITS_IS.DSRC.IntersectionStatusObject._cont))
def test_each_intersection_status_bit_is_read_by_its_name(flag):
    data = samples.simple_spatem(status_bits=(flag,))
    assert status_flags(decode_spatem(data).intersections[0]) == (flag,)


# ---- round trip ---------------------------------------------------------------------------

@pytest.mark.parametrize('doc', [
    samples.red_green_document(),
    samples.red_green_document(T0 + 0.0371, revision=100, intersection_id=65535,
                               group_id=255),
    samples.every_state_document(),
    samples.every_state_document(T0 + 12.3456),
], ids=['red-green', 'largest-ids', 'every-state', 'off-the-grid'])
def test_encode_decode_round_trip_within_a_twentieth(doc):
    data = encode_spatem(doc, samples.STATION)
    assert same_times(decoded_directly(data, doc.stamp, doc.intersection_id), doc) \
        <= ROUND_TRIP_S
    got = received_document(data, doc.stamp + 0.01, intersection_id=doc.intersection_id)
    assert same_times(got, doc) <= ROUND_TRIP_S
    assert got.source == f'etsi_spatem station {samples.STATION} from 192.0.2.7'


def test_round_trip_across_the_hour():
    stamp = T0 - (T0 % 3600.0) + 3590.0  # hh:59:50
    doc = SpatDocument(1, 0, stamp, STOP_LINE, (SignalGroup(1, (
        event('red', stamp - 25.0, stamp + 30.0, stamp + 36.0, stamp + 32.0),  # hh:59:25..
        event('green', stamp + 36.0, stamp + 80.0))),))                        # ..hh+1:01:10
    assert same_times(received_document(encode_spatem(doc, 1), stamp + 0.01), doc) \
        <= ROUND_TRIP_S


def test_a_time_an_hour_ahead_comes_back_as_the_widest_bound():
    doc = SpatDocument(1, 0, T0, STOP_LINE, (SignalGroup(1, (
        event('dark', T0 - 1.0, T0 + 10.0, T0 + 7200.0, T0 + 20.0),)),))
    ev = received_document(encode_spatem(doc, 1)).groups[0].events[0]
    assert ev.max_end == pytest.approx(T0 + INDEFINITE_S, abs=0.001)
    assert ev.min_end == pytest.approx(T0 + 10.0, abs=0.05)


def test_a_time_a_timemark_cannot_place_is_an_encode_error():
    late = SpatDocument(1, 0, T0, STOP_LINE, (SignalGroup(1, (
        event('red', T0 - 1.0, T0 + 2400.0),)),))
    with pytest.raises(EncodeError, match='half an hour'):
        encode_spatem(late, 1)
    with pytest.raises(EncodeError, match='intersection id'):
        encode_spatem(replace(late, intersection_id=65536), 1)
    with pytest.raises(EncodeError, match='station id'):
        encode_spatem(samples.red_green_document(), 2 ** 32)


# ---- unknown and absent timing: the widest bound the message allows ------------------------

def one_event(phase: str, timing: dict | None, *more) -> SignalEvent | tuple:
    data = samples.simple_spatem(states=[movement(1, (phase, timing), *more)])
    events = received_document(data).groups[0].events
    return events[0] if not more else events


def test_absent_start_time_is_the_message_time_then_the_previous_earliest_end():
    first, second = one_event(
        'stop-And-Remain', raw_timing(T0, None, T0 + 10.0, T0 + 16.0, T0 + 12.0),
        ('protected-Movement-Allowed', raw_timing(T0, None, T0 + 40.0, T0 + 40.0, T0 + 40.0)))
    assert first.start == pytest.approx(T0, abs=0.001)
    assert second.start == pytest.approx(first.min_end)
    assert second.start == pytest.approx(T0 + 10.0, abs=0.05)


def test_unknown_min_end_time_is_the_events_start():
    ev = one_event('stop-And-Remain', raw_timing(T0, T0 - 5.0, None, T0 + 16.0, T0 + 12.0,
                                                 marks={'minEndTime': TIME_MARK_UNKNOWN}))
    assert ev.min_end == ev.start == pytest.approx(T0 - 5.0, abs=0.05)
    assert ev.max_end == pytest.approx(T0 + 16.0, abs=0.05)


def test_min_end_time_more_than_an_hour_ahead_is_an_hour_ahead():
    ev = one_event('stop-And-Remain', raw_timing(T0, T0 - 5.0,
                                                 marks={'minEndTime': TIME_MARK_INDEFINITE}))
    assert ev.min_end == pytest.approx(T0 + INDEFINITE_S, abs=0.001)
    assert ev.max_end == ev.likely_end == ev.min_end


@pytest.mark.parametrize('max_end_mark', [None, TIME_MARK_INDEFINITE, TIME_MARK_UNKNOWN],
                         ids=['absent', '36000', '36001'])
def test_absent_or_unknown_max_end_time_is_an_hour_ahead(max_end_mark):
    marks = {} if max_end_mark is None else {'maxEndTime': max_end_mark}
    ev = one_event('stop-And-Remain', raw_timing(T0, T0 - 5.0, T0 + 10.0, None, T0 + 12.0,
                                                 marks=marks))
    assert ev.max_end == pytest.approx(T0 + INDEFINITE_S, abs=0.001)
    assert ev.likely_end == pytest.approx(T0 + 12.0, abs=0.05)


@pytest.mark.parametrize('phase', list(PHASE_STATES))
def test_absent_likely_time_is_the_conservative_end(phase):
    ev = one_event(phase, raw_timing(T0, T0 - 5.0, T0 + 10.0, T0 + 16.0))
    # a go state may end at its earliest, any other lasts until its latest
    conservative = ev.min_end if PHASE_STATES[phase][0] in GO_STATES else ev.max_end
    assert ev.likely_end == conservative
    assert (ev.min_end, ev.max_end) == (pytest.approx(T0 + 10.0, abs=0.05),
                                        pytest.approx(T0 + 16.0, abs=0.05))


def test_no_timing_at_all_is_the_widest_bound():
    ev = one_event('stop-And-Remain', None)
    assert ev.start == ev.min_end == pytest.approx(T0, abs=0.001)
    assert ev.max_end == ev.likely_end == pytest.approx(T0 + INDEFINITE_S, abs=0.001)


# ---- the receiver clock's offset ----------------------------------------------------------

def offset_stream(rx: V2xReceiver, offset: float, n: int = 40):
    """n documents 0.1 s apart, each received `offset` s after its message time plus a
    delivery of 1..19 ms (2 ms at the fastest); the last Received and its document."""
    got = None
    for k in range(n):
        stamp = T0 + k * 0.1
        delivery = 0.002 + (k * 7 % 18) * 0.001
        got = rx.on_datagram(encode_spatem(samples.red_green_document(stamp), 42), SENDER,
                             stamp + offset + delivery)
    return got, samples.red_green_document(T0 + (n - 1) * 0.1)


def test_receiver_clock_0_8_s_ahead_is_measured_and_corrected():
    rx = receiver('measured')
    got, sent = offset_stream(rx, 0.8)
    assert got.document is not None, got.text
    status = rx.status(T0 + 5.0)
    # the lower envelope: the offset plus the fastest delivery of the window (to 1 ms: the
    # message time's milliseconds are rounded down)
    assert status['clock_offset_s'] == pytest.approx(0.802, abs=0.0011)
    assert rx.stats.accepted == 40 and not rx.stats.rejected
    # the document's times are the receiver clock's: the sender's moved by the offset
    assert same_times(got.document, shifted(sent, 0.8)) <= ROUND_TRIP_S


def test_receiver_clock_offset_is_measured_but_not_applied_when_the_clock_is_trusted():
    rx = receiver('none')
    got, sent = offset_stream(rx, 0.8)
    assert rx.status(T0 + 5.0)['clock_offset_s'] == pytest.approx(0.802, abs=0.0011)
    assert same_times(got.document, sent) <= ROUND_TRIP_S


def test_receiver_clock_1_5_s_off_is_refused():
    rx = receiver('measured')
    got, _sent = offset_stream(rx, 1.5, n=5)
    assert got.document is None and got.reason == CLOCK_OFFSET
    assert rx.stats.rejected[CLOCK_OFFSET] == 5 and rx.stats.accepted == 0
    assert rx.status(T0 + 5.0)['clock_offset_s'] == pytest.approx(1.5, abs=0.02)


@pytest.mark.parametrize('offset', [-1.2, 2.5])
def test_message_time_beyond_offset_and_delivery_is_refused(offset):
    got = receiver().on_datagram(encode_spatem(samples.red_green_document(), 42), SENDER,
                                 T0 + offset)
    assert got.reason == CLOCK_OFFSET


# ---- revision: MsgCount wraps at 128 ------------------------------------------------------

def send_revisions(rx: V2xReceiver, revisions, start: float = T0):
    """One document per revision 0.1 s apart (each a schedule change: the red's end moves),
    sent as encode_spatem sends it (modulo 128); the Received of each."""
    out = []
    for k, revision in enumerate(revisions):
        stamp = start + k * 0.1
        doc = SpatDocument(1, revision, stamp, STOP_LINE, (SignalGroup(1, (
            event('red', T0 - 5.0, T0 + 10.0 + k, T0 + 16.0 + k),)),))
        out.append(rx.on_datagram(encode_spatem(doc, 42), SENDER, stamp + 0.01))
    return out


def test_revision_wrap_127_0_1_is_unwrapped_to_128_129():
    got = send_revisions(receiver(), [126, 127, 128, 129, 130])
    assert [g.text for g in got] == ['accepted'] * 5
    assert [g.document.revision for g in got] == [126, 127, 128, 129, 130]
    assert decode_spatem(encode_spatem(samples.red_green_document(revision=128), 1)) \
        .intersections[0]['revision'] == 0


def test_revision_wraps_more_than_once():
    revisions = list(range(120, 400, 7))
    got = send_revisions(receiver(), revisions)
    assert [g.document.revision for g in got] == revisions


def test_backwards_revision_is_refused_and_holds_the_source_in_doubt():
    rx = receiver(clear_after_s=2.0)
    back, later = send_revisions(rx, [6, 5, 7])[1:]
    assert back.document is None and back.reason == REVISION_BACK
    # the trust holds a fault: the next (valid) document is held until it clears
    assert later.document is None and later.reason == HELD
    assert rx.stats.rejected == {REVISION_BACK: 1, HELD: 1}
    after = send_revisions(rx, [8], start=T0 + 2.5)[0]
    assert after.text == 'accepted' and after.document.revision == 8


def test_revision_back_across_the_wrap_below_zero_is_refused():
    # 3 then 100: 31 behind 3 across the wrap, which would be revision -28
    rx = receiver()
    first, back = send_revisions(rx, [3, 100])
    assert first.text == 'accepted'
    assert back.reason == REVISION_BACK and 'modulo 128' in back.detail
    assert rx.trust.fault(T0 + 0.2)
