"""Fixed-time plan, timeline and schedule: phases to the millisecond, the document's shape."""
from __future__ import annotations

import pytest
from eco_common.spat_codec import decode, encode
from hypothesis import given, settings
from hypothesis import strategies as st
from spat_sim.signal_plan import (
    ANY_RED,
    ExtensionOutlook,
    PlanError,
    SignalPlan,
    Timeline,
    schedule,
)

MS = 0.001
T0 = 1_765_700_000.25  # wall-clock ROS seconds: millisecond accuracy must hold out here
PLAN = SignalPlan()


def test_reference_plan():
    assert (PLAN.red_s, PLAN.yellow_s, PLAN.green_s) == (34.8, 3.2, 55.1)
    assert PLAN.cycle_s == pytest.approx(93.1, abs=1e-9)
    assert PLAN.stop_line == 160.0


@pytest.mark.parametrize('anchor', [0.0, 12.345, T0])
@pytest.mark.parametrize('cycle', [0, 1, 5, -1])
def test_phase_boundaries_to_the_millisecond(anchor, cycle):
    tl = Timeline(PLAN, anchor)
    red = anchor + cycle * 93.1
    green = red + 34.8
    yellow = green + 55.1
    nxt = yellow + 3.2
    expect = [(red - MS, 'yellow'), (red, 'red'), (red + MS, 'red'), (green - MS, 'red'),
              (green + MS, 'green'), (yellow - MS, 'green'), (yellow + MS, 'yellow'),
              (nxt - MS, 'yellow'), (nxt + MS, 'red')]
    for t, state in expect:
        assert tl.phase_at(t).state == state, (t - anchor, state)
    phase = tl.phase_at(green + MS)
    assert phase.start == pytest.approx(green, abs=1e-6)
    assert phase.end == pytest.approx(yellow, abs=1e-6)
    assert phase.cycle == cycle


def test_red_begins_at_the_anchor_by_default_and_offset_shifts_it():
    assert Timeline(PLAN, 100.0).phase_at(100.0).state == 'red'
    assert Timeline(PLAN, 100.0).phase_at(100.0 - MS).state == 'yellow'
    shifted = Timeline(SignalPlan(red_offset_s=5.0), 100.0)
    assert shifted.phase_at(104.999).state == 'yellow'
    assert shifted.phase_at(105.0).state == 'red' and shifted.phase_at(105.0).start == 105.0
    early = Timeline(SignalPlan(red_offset_s=-10.0), 100.0)
    assert early.phase_at(100.0).state == 'red'
    assert early.phase_at(100.0).end == pytest.approx(124.8)


def test_extension_stretches_one_red_and_shifts_what_follows():
    tl = Timeline(PLAN, 0.0).extended(1, 4.0, trigger_time=120.0)
    assert tl.phase_at(93.1 + 34.8 + 3.999).state == 'red'
    assert tl.phase_at(93.1 + 34.8 + 4.001).state == 'green'
    assert tl.phase_at(34.8 + MS).state == 'green'           # the earlier cycle is untouched
    assert tl.cycle_begin(2) == pytest.approx(2 * 93.1 + 4.0)
    assert tl.phase_at(2 * 93.1 + 4.0 - MS).state == 'yellow'
    assert tl.phase_at(2 * 93.1 + 4.0 + MS).state == 'red'
    with pytest.raises(PlanError):
        tl.extended(1, 2.0, trigger_time=121.0)


@pytest.mark.parametrize('kwargs, field', [
    ({'red_s': 0.0}, 'red_s'), ({'green_s': -1.0}, 'green_s'),
    ({'yellow_s': float('nan')}, 'yellow_s'), ({'red_offset_s': float('inf')}, 'red_offset_s'),
    ({'intersection_id': 1.5}, 'intersection_id'), ({'stop_line': True}, 'stop_line'),
])
def test_invalid_plans_are_refused_with_the_field(kwargs, field):
    with pytest.raises(PlanError) as info:
        SignalPlan(**kwargs)
    assert info.value.field == field


@pytest.mark.parametrize('stamp', [T0 - 5.0, T0, T0 + 34.8, T0 + 40.0, T0 + 92.0, T0 + 500.0])
def test_schedule_keeps_the_event_in_force_and_covers_two_cycles(stamp):
    doc = schedule(Timeline(PLAN, T0), stamp, revision=3)
    events = doc.group(1).events
    assert doc.stamp == stamp and doc.revision == 3 and doc.stop_line == 160.0
    assert events[0].start <= stamp < events[0].likely_end
    assert events[-1].likely_end >= stamp + 2 * 93.1
    assert events[-2].likely_end < stamp + 2 * 93.1  # and not much more than that
    assert decode(encode(doc)) == doc
    order = ['red', 'green', 'yellow']
    for prev, cur in zip(events, events[1:], strict=False):
        assert order.index(cur.state) == (order.index(prev.state) + 1) % 3
        assert cur.start == prev.likely_end


def test_red_max_end_carries_the_actuated_bound():
    outlook = ExtensionOutlook(ANY_RED, 6.0)
    events = schedule(Timeline(PLAN, 0.0), 0.0, 0, outlook).group().events
    for ev in events:
        assert ev.min_end == ev.likely_end
        if ev.state == 'red':
            assert ev.max_end == pytest.approx(ev.likely_end + 6.0)
        else:
            assert ev.max_end == ev.likely_end
    assert events[0].max_end == pytest.approx(40.8)
    plain = schedule(Timeline(PLAN, 0.0), 0.0, 0).group().events
    assert all(ev.max_end == ev.likely_end for ev in plain)


def test_repeat_outlook_bounds_add_up_from_the_first_extendable_red():
    outlook = ExtensionOutlook(first_cycle=1, max_extension_s=2.0, repeat=True)
    reds = [ev for ev in schedule(Timeline(PLAN, 0.0), 0.0, 0, outlook, 3).group().events
            if ev.state == 'red']
    assert [round(r.max_end - r.likely_end, 6) for r in reds] == [0.0, 2.0, 4.0]


@settings(max_examples=200, deadline=None, database=None)
@given(stamp=st.floats(min_value=-1e5, max_value=1e5),
       extension=st.floats(min_value=0.0, max_value=6.0),
       probe=st.floats(min_value=0.0, max_value=200.0),
       trigger=st.floats(min_value=0.0, max_value=93.0))
def test_conservative_reading_never_says_green_when_it_is_not(stamp, extension, probe, trigger):
    """Before the extension is known, the conservative green is green whatever it turns out."""
    base = Timeline(PLAN, 0.0)
    doc = schedule(base, stamp, 0, ExtensionOutlook(ANY_RED, 6.0))
    before = doc.group()
    fired_at = stamp + trigger
    truth = base.extended(base.red_for(fired_at), extension, fired_at)
    t = stamp + probe
    if before.state_at(t, conservative=True) == 'green':
        assert truth.phase_at(t).state == 'green'
    # The document is on a microsecond grid, its stamp too: the event in force is exact.
    assert before.events[0].start <= doc.stamp < before.events[0].likely_end
    assert before.state_at(doc.stamp) == base.phase_at(doc.stamp).state


@settings(max_examples=200, deadline=None, database=None)
@given(t=st.floats(min_value=-1e6, max_value=1e6), anchor=st.floats(min_value=-1e5, max_value=1e5))
def test_phase_at_always_contains_t(t, anchor):
    tl = Timeline(PLAN, anchor).extended(3, 6.0, 0.0)
    phase = tl.phase_at(t)
    assert phase.start <= t < phase.end
    assert phase.state in ('red', 'green', 'yellow')
