"""The revision rule (eco_common.spat_revision): what a schedule change may do without one."""
from __future__ import annotations

from dataclasses import replace

from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from eco_common.spat_revision import revision_change
from hypothesis import given, settings
from hypothesis import strategies as st


def doc(*events: SignalEvent, stamp: float = 800.0, stop_line: float = 160.0,
        group: int = 1) -> SpatDocument:
    return SpatDocument(1, 5, stamp, stop_line, (SignalGroup(group, tuple(events)),))


def ev(state, start, min_end, max_end=None, likely=None) -> SignalEvent:
    max_end = min_end if max_end is None else max_end
    return SignalEvent(state, start, min_end, max_end, min_end if likely is None else likely)


GREEN = ev('green', 890.0, 945.1)
YELLOW = ev('yellow', 945.1, 948.3)
TRAILING_RED = ev('red', 950.008, 984.808, 990.808)  # its end is uncertain by 6 s


def test_the_issue_case_a_green_appended_after_an_uncertain_trailing_red_needs_none():
    """The false spat_schedule_without_revision of issue 21, as spat_sim sent it."""
    before = doc(GREEN, YELLOW, TRAILING_RED)
    after = doc(GREEN, YELLOW, TRAILING_RED, ev('green', 984.808, 1039.908), stamp=800.1)
    assert revision_change(before, after) == ''


def test_appending_inside_the_uncertain_end_needs_none_before_its_min_end_one():
    before = doc(GREEN, YELLOW, TRAILING_RED)
    later = doc(GREEN, YELLOW, TRAILING_RED, ev('green', 988.0, 1040.0))
    early = doc(GREEN, YELLOW, TRAILING_RED, ev('green', 980.0, 1040.0))
    assert revision_change(before, later) == ''
    assert 'red from 950.008' in revision_change(before, early)


def test_narrowing_an_uncertain_end_inside_the_old_range_needs_none():
    before = doc(TRAILING_RED, ev('green', 984.808, 1039.908))
    for lo, hi in ((984.808, 984.808), (986.0, 990.808), (987.0, 988.0), (990.808, 990.808)):
        assert revision_change(before, doc(ev('red', 950.008, lo, hi),
                                           ev('green', 984.808, 1039.908))) == ''


def test_an_end_range_that_widens_or_leaves_the_old_one_needs_one():
    before = doc(TRAILING_RED, ev('green', 984.808, 1039.908))
    for lo, hi in ((984.0, 990.808), (984.808, 991.0), (983.0, 992.0)):
        after = doc(ev('red', 950.008, lo, hi), ev('green', 984.808, 1039.908))
        assert revision_change(before, after).startswith('group 1 at t=950.008')


def test_likely_end_moves_freely():
    before = doc(ev('red', 950.0, 984.8, 990.8, likely=984.8), ev('green', 984.8, 1040.0))
    after = doc(ev('red', 950.0, 984.8, 990.8, likely=990.0), ev('green', 984.8, 1040.0))
    assert revision_change(before, after) == ''


def test_a_moved_start_a_new_state_or_a_shifted_later_event_needs_one():
    before = doc(GREEN, YELLOW, ev('red', 948.3, 983.1))
    shifted = doc(ev('green', 890.0, 946.1), ev('yellow', 946.1, 949.3), ev('red', 949.3, 984.1))
    assert 'green from 890.000' in revision_change(before, shifted)
    other_state = doc(GREEN, ev('red', 945.1, 948.3), ev('red', 948.3, 983.1))
    assert 'yellow from 945.100' in revision_change(before, other_state)
    cut_short = doc(GREEN, ev('yellow', 945.1, 946.0), ev('red', 946.0, 983.1))
    assert 'ending in [946.000, 946.000]' in revision_change(before, cut_short)


def test_another_stop_line_or_other_groups_need_one():
    before = doc(GREEN, YELLOW)
    assert revision_change(before, doc(GREEN, YELLOW, stop_line=170.0)).startswith('stop line')
    assert revision_change(before, doc(GREEN, YELLOW, group=2)).startswith('signal groups')


def test_a_rolling_window_that_dropped_the_past_needs_none():
    before = doc(GREEN, YELLOW, TRAILING_RED)
    assert revision_change(before, doc(YELLOW, TRAILING_RED, stamp=946.0)) == ''
    assert revision_change(before, doc(ev('green', 984.808, 1039.908), stamp=985.0)) == ''


def test_an_actuated_green_past_its_minimum_moves_its_successors_without_a_revision():
    """SUMO's actuated green, 3 s past its minimum: each tick its earliest end (and so the
    start of the ego's green after it) moves with the clock; the schedule is only told
    more precisely, so no revision (one per tick was what the old rule asked)."""
    def at(now: float) -> SpatDocument:
        return doc(ev('red', 950.0, now + 3.0, 990.0, likely=975.0),
                   ev('green', now + 3.0, now + 18.0, 1035.0),
                   ev('yellow', 1035.0, 1038.0), stamp=now)
    chain = [at(960.0 + 0.1 * k) for k in range(50)]
    assert all(revision_change(a, b) == '' for a, b in zip(chain, chain[1:], strict=False))
    assert revision_change(chain[0], chain[-1]) == ''
    # the switch itself, at 968.2: the green has begun, its start is now a point in the
    # old range, its end range narrowed
    switched = doc(ev('green', 968.2, 983.2, 1035.0), ev('yellow', 1035.0, 1038.0),
                   stamp=968.3)
    assert revision_change(chain[-1], switched) == ''
    # a successor that moves earlier than its predecessor's earliest end, or past its
    # latest, is a change
    early = doc(ev('red', 950.0, 963.0, 990.0), ev('green', 962.0, 977.0, 1035.0),
                stamp=960.0)
    assert 'green from 963.000' in revision_change(chain[0], early)
    late = doc(ev('green', 991.0, 1006.0, 1035.0), stamp=991.0)
    assert revision_change(chain[0], late).startswith('group 1')


# A chain of changes that each needed no revision needs none end to end: the trust compares
# with the last document it accepted, which a lossy channel may leave far behind.
step = st.sampled_from(['append', 'narrow_low', 'narrow_high', 'roll', 'creep'])


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(step, st.floats(0.0, 1.0)), min_size=1, max_size=12))
def test_allowed_changes_compose(steps):
    events = [ev('red', 0.0, 30.0, 36.0)]
    chain = [doc(*events, stamp=0.0)]
    for kind, x in steps:
        last = events[-1]
        if kind == 'append':
            start = last.min_end + x * (last.max_end - last.min_end)
            state = 'green' if last.state == 'red' else 'red'
            events.append(ev(state, start, start + 20.0, start + 20.0 + 6.0 * (state == 'red')))
        elif kind == 'narrow_low':
            lo = last.min_end + x * (last.max_end - last.min_end)
            events[-1] = replace(last, min_end=lo, likely_end=lo)
        elif kind == 'narrow_high':
            hi = last.max_end - x * (last.max_end - last.min_end)
            events[-1] = replace(last, max_end=hi, likely_end=last.min_end)
        elif kind == 'creep':
            # the first event's earliest end moves forward; each successor that started
            # at its predecessor's earliest end starts no earlier than the new one
            first = events[0]
            lo = first.min_end + x * (first.max_end - first.min_end)
            events[0] = replace(first, min_end=lo, likely_end=max(first.likely_end, lo))
            for k in range(1, len(events)):
                before, ev_k = events[k - 1], events[k]
                start = max(ev_k.start, before.min_end)
                low = max(ev_k.min_end, start)
                events[k] = replace(ev_k, start=start, min_end=low,
                                    likely_end=max(ev_k.likely_end, low))
        elif len(events) > 1:
            events.pop(0)
        chain.append(doc(*events, stamp=chain[-1].stamp + 0.1))
    for a, b in zip(chain, chain[1:], strict=False):
        assert revision_change(a, b) == ''
    for b in chain[1:]:
        assert revision_change(chain[0], b) == ''
