"""SPaT trust: one consistent source, the size limit, and the remembered reds."""
from __future__ import annotations

import json
from dataclasses import replace

import pytest
from eco_common.spat_codec import (
    MAX_DOCUMENT_BYTES,
    SignalEvent,
    SignalGroup,
    SpatDocument,
    SpatError,
    decode,
    encode,
    to_dict,
)
from eco_common.spat_revision import revision_change
from eco_common.spat_trust import (
    PUBLISHERS,
    REVISION_BACK,
    SCHEDULE_CHANGED,
    STAMP_BACK,
    TWO_WRITERS,
    RedMemory,
    SpatTrust,
    check_consistent,
)


def real(stamp: float, revision: int = 3, red_end: float = 130.0) -> SpatDocument:
    """The real source: red until red_end, then green 25 s, yellow 3 s, red again."""
    events = (SignalEvent('red', 100.0, red_end, red_end, red_end),
              SignalEvent('green', red_end, red_end + 25, red_end + 25, red_end + 25),
              SignalEvent('yellow', red_end + 25, red_end + 28, red_end + 28, red_end + 28),
              SignalEvent('red', red_end + 28, red_end + 58, red_end + 58, red_end + 58))
    return SpatDocument(7, revision, stamp, 160.0, (SignalGroup(1, events),))


def forged_green(stamp: float, revision: int = 3) -> SpatDocument:
    """The attacker's forged document: green for 60 s from now."""
    ev = SignalEvent('green', stamp, stamp + 60, stamp + 60, stamp + 60)
    return SpatDocument(7, revision, stamp, 160.0, (SignalGroup(1, (ev,)),))


def test_a_steady_stream_of_one_source_is_accepted_throughout():
    trust = SpatTrust()
    for k in range(50):
        t = 110.0 + 0.1 * k
        assert trust.on_document(real(t), t, sequence=k + 1).accepted
        trust.on_publishers(1, t)
    assert trust.fault(115.0) == '' and trust.rejected == 0


def test_likely_end_may_move_without_a_revision_bump():
    doc = real(110.0)
    g = doc.groups[0]
    # a red whose end may vary in [125, 135]: the prediction moves, the schedule does not
    ev0 = SignalEvent('red', 100.0, 125.0, 135.0, 128.0)
    a = replace(doc, groups=(SignalGroup(1, (ev0, *g.events[1:])),))
    b = replace(a, stamp=110.1, groups=(SignalGroup(1, (replace(ev0, likely_end=131.0),
                                                        *g.events[1:])),))
    assert check_consistent(a, b).accepted


def test_a_rolling_horizon_is_the_same_schedule():
    early = real(110.0)
    later = replace(real(131.0), groups=(SignalGroup(1, real(131.0).groups[0].events[1:]),))
    assert revision_change(early, later) == ''


def test_stamp_going_back_is_rejected_without_a_fault():
    trust = SpatTrust()
    assert trust.on_document(real(110.0), 110.0).accepted
    verdict = trust.on_document(real(109.5), 110.1)
    assert not verdict.accepted and not verdict.fault
    assert verdict.reason.startswith(STAMP_BACK)
    assert trust.fault(110.1) == ''


def test_revision_going_back_is_rejected_and_a_fault_until_it_clears():
    trust = SpatTrust(clear_after_s=2.0)
    assert trust.on_document(real(110.0, revision=4), 110.0).accepted
    verdict = trust.on_document(real(110.1, revision=3), 110.1)
    assert not verdict.accepted and verdict.fault
    assert verdict.reason.startswith(REVISION_BACK)
    assert trust.fault(111.0).startswith(REVISION_BACK)
    assert trust.fault(112.2) == ''  # 2 s without new evidence


def test_schedule_change_without_revision_bump_is_rejected_and_a_fault():
    trust = SpatTrust()
    assert trust.on_document(real(110.0), 110.0).accepted
    early_green = real(110.1, red_end=115.0)  # same revision, red ends 15 s early
    verdict = trust.on_document(early_green, 110.1)
    assert not verdict.accepted and verdict.fault
    assert verdict.reason.startswith(SCHEDULE_CHANGED) and 'red' in verdict.reason
    # with a revision bump the same change is a legitimate new plan
    assert check_consistent(real(110.0), real(110.1, revision=4, red_end=115.0)).accepted


@pytest.mark.parametrize(('forged_start', 'forged_revision'),
                         [(None, 3), (-1000.0, 3), (None, 999)])
def test_forged_green_after_every_real_document_is_a_fault(forged_start, forged_revision):
    trust = SpatTrust()
    verdicts = []
    for k in range(20):
        t = 110.0 + 0.1 * k
        verdicts.append(trust.on_document(real(t), t))
        forged = forged_green(t + 0.001, forged_revision)
        if forged_start is not None:  # a green that claims to have begun long ago
            ev = replace(forged.groups[0].events[0], start=forged_start)
            forged = replace(forged, groups=(SignalGroup(1, (ev,)),))
        verdicts.append(trust.on_document(forged, t + 0.001))
    assert any(v.fault for v in verdicts)
    assert trust.fault(112.0)


def test_a_second_publisher_is_a_fault_while_it_is_seen():
    trust = SpatTrust(clear_after_s=1.0)
    trust.on_publishers(1, 10.0)
    assert trust.fault(10.0) == ''
    trust.on_publishers(2, 10.5)
    assert trust.fault(10.6).startswith(PUBLISHERS) and '2 publishers' in trust.fault(10.6)
    trust.on_publishers(2, 11.0)
    assert trust.fault(11.9)
    trust.on_publishers(1, 12.0)
    assert trust.fault(12.1) == ''
    assert trust.faults == 1


def test_two_interleaved_writers_show_in_the_sequence_numbers():
    trust = SpatTrust()
    trust.on_document(real(110.0), 110.0, sequence=41)
    trust.on_document(real(110.05), 110.05, sequence=1)  # another writer, same content
    assert trust.fault(110.1).startswith(TWO_WRITERS)


def test_after_a_fault_the_remaining_source_becomes_the_baseline():
    trust = SpatTrust(clear_after_s=1.0)
    trust.on_document(real(110.0, revision=9), 110.0)
    assert trust.on_document(real(110.1, revision=0), 110.1).fault  # restarted source
    for k in range(2, 30):
        t = 110.0 + 0.1 * k
        assert trust.on_document(real(t, revision=0), t).accepted
    assert trust.fault(113.0) == ''


def test_red_memory_keeps_an_announced_red_against_a_later_green():
    mem = RedMemory()
    mem.add(real(110.0))
    assert mem.red_until(7, 1, 120.0) == 130.0
    mem.add(forged_green(120.0))  # accepted or not, a green never shortens a red
    assert mem.red_until(7, 1, 120.0) == 130.0
    assert mem.red_until(7, 1, 131.0) is None  # the red is over
    assert mem.red_until(8, 1, 120.0) is None  # another intersection
    mem.add(real(131.0))  # pruned once over
    assert all(end >= 131.0 for end in mem._reds.values())


def test_an_oversized_document_is_rejected_before_parsing():
    doc = real(110.0)
    padded = to_dict(doc)
    padded['pad'] = 'x' * (MAX_DOCUMENT_BYTES + 1)
    text = json.dumps(padded)
    with pytest.raises(SpatError, match='too large') as err:
        decode(text)
    assert 'spat_max_bytes' in str(err.value) and str(MAX_DOCUMENT_BYTES) in str(err.value)
    # not even valid JSON: the size alone decides, no parse error is reached
    with pytest.raises(SpatError, match='too large'):
        decode('{' * (MAX_DOCUMENT_BYTES + 1))
    with pytest.raises(SpatError, match='too large'):
        decode(b' ' * 2048 + encode(doc).encode(), max_bytes=2048)
    # multi-byte characters count in bytes, not characters
    with pytest.raises(SpatError, match='too large'):
        decode('"' + 'é' * 700 + '"', max_bytes=1024)
    assert decode(encode(doc)) == doc
    assert decode(encode(doc), max_bytes=len(encode(doc))) == doc
