"""Actuated red extension through the pure SPaT generator: once, at the right moment, one
revision, and the schedule change that was specified (and no other)."""
from __future__ import annotations

import pytest
from eco_common.spat_codec import decode, encode
from eco_common.trajectory import OdomSample
from hypothesis import given, settings
from hypothesis import strategies as st
from spat_sim.actuation import ActuationError, ExtensionConfig
from spat_sim.generator import GeneratorConfig, SpatGenerator
from spat_sim.signal_plan import SignalPlan

MS = 0.001
START = 1000.0


def odom_drive(t_start, s_start, v, dt=0.02, until_s=200.0):
    k = 0
    while True:
        s = s_start + v * k * dt
        yield OdomSample(t_start + k * dt, s, v)
        if s >= until_s:
            return
        k += 1


def make(mode='distance', extension=4.0, **kw):
    cfg = ExtensionConfig(mode=mode, red_extension_s=extension, **kw)
    return SpatGenerator(SignalPlan(), cfg, GeneratorConfig(), START)


def run_drive(gen, v=5.0, s_start=-10.0, until_s=200.0, tick=0.1):
    """Feed odometry at 50 Hz and take a document every `tick`; returns the documents."""
    docs, next_tick = [], START
    for sample in odom_drive(START, s_start, v, until_s=until_s):
        gen.on_odom(sample)
        while next_tick <= sample.t:
            docs.append(gen.document(next_tick))
            next_tick += tick
    return docs


def red_of(doc, t):
    ev = doc.group().event_at(t)
    assert ev is not None and ev.state == 'red'
    return ev


def test_a_sample_on_the_trigger_point_fires_at_its_own_time():
    """eco_common.crossing: a sample that has reached the point (to 1 µm) fires."""
    gen = make()
    gen.on_odom(OdomSample(START, 109.9, 5.0))
    gen.on_odom(OdomSample(START + 0.02, 110.0 - 1e-7, 5.0))   # 160 - 50, to rounding
    assert [f.trigger_time for f in gen.actuator.fired] == [START + 0.02]


def test_distance_trigger_fires_once_at_the_interpolated_moment():
    gen = make()
    docs = run_drive(gen)
    t0 = START + 2.0                                   # s = -10 m at 5 m/s
    fired = gen.actuator.fired
    assert len(fired) == 1
    assert fired[0].trigger_time == pytest.approx(t0 + 110.0 / 5.0, abs=MS)  # s = 160 - 50
    assert fired[0].cycle == 0 and fired[0].seconds == 4.0
    extension_changes = [c for c in gen.changes if c.extension is not None]
    assert len(extension_changes) == 1
    # Documents before the trigger carry the bound; from the trigger on, the certain red.
    before = [d for d in docs if d.stamp < fired[0].trigger_time]
    after = [d for d in docs if d.stamp >= fired[0].trigger_time]
    assert before and after
    rev_before = {d.revision for d in before if d.stamp > t0}
    rev_after = {d.revision for d in after}
    assert len(rev_before) == 1 and rev_after == {rev_before.pop() + 1}
    red_b = red_of(before[-1], t0 + 30.0)
    red_a = red_of(after[0], t0 + 30.0)
    assert red_b.likely_end == pytest.approx(t0 + 34.8, abs=MS)
    assert red_b.max_end == pytest.approx(t0 + 34.8 + 6.0, abs=MS)
    assert red_a.start == red_b.start
    assert red_a.likely_end == red_a.min_end == red_a.max_end
    assert red_a.likely_end == pytest.approx(red_b.likely_end + 4.0, abs=1e-6)


def test_after_the_extension_every_later_event_shifts_by_it():
    gen = make(extension=6.0)
    docs = run_drive(gen)
    trig = gen.actuator.fired[0].trigger_time
    last_before = max((d for d in docs if d.stamp < trig), key=lambda d: d.stamp)
    first_after = min((d for d in docs if d.stamp >= trig), key=lambda d: d.stamp)
    b, a = last_before.group().events, first_after.group().events
    assert [e.state for e in a[:len(b)]] == [e.state for e in b]
    for i, (eb, ea) in enumerate(zip(b, a, strict=False)):
        if i == 0:
            assert ea.start == eb.start
        else:
            assert ea.start == pytest.approx(eb.start + 6.0, abs=1e-6)
        assert ea.likely_end == pytest.approx(eb.likely_end + 6.0, abs=1e-6)
        assert ea.max_end == ea.likely_end  # nothing left to extend
    for d in docs:
        assert decode(encode(d)) == d


def test_no_revision_change_without_a_plan_change():
    gen = make()
    revisions = {gen.document(START + k * 0.1).revision for k in range(2000)}
    assert revisions == {0}


def test_zero_extension_makes_the_red_certain_without_a_revision():
    """A 0 s extension only narrows the red's [min_end, max_end]: eco_common.spat_revision
    needs no new revision for that, so spat_sim keeps it."""
    gen = make(extension=0.0)
    docs = run_drive(gen)
    trig = gen.actuator.fired[0].trigger_time
    before = max((d for d in docs if d.stamp < trig), key=lambda d: d.stamp)
    after = min((d for d in docs if d.stamp >= trig), key=lambda d: d.stamp)
    red = after.group().events[0]
    assert before.group().events[0].max_end == pytest.approx(START + 2.0 + 34.8 + 6.0, abs=MS)
    assert red.max_end == red.likely_end == pytest.approx(START + 2.0 + 34.8, abs=MS)
    assert after.revision == before.revision
    assert not [c for c in gen.changes if c.extension is not None]


def test_trigger_during_green_extends_the_next_red():
    # At 0.8 m/s the vehicle reaches s = 110 m 137.5 s after t0, 44.4 s into cycle 1: green.
    gen = make(extension=4.0)
    run_drive(gen, v=0.8, s_start=-0.8, until_s=115.0, tick=1.0)
    t0 = START + 1.0
    fired = gen.actuator.fired
    assert len(fired) == 1
    assert fired[0].trigger_time == pytest.approx(t0 + 110.0 / 0.8, abs=MS)
    assert fired[0].cycle == 2
    tl = gen.timeline
    assert tl.phase_at(t0 + 2 * 93.1 + 34.8 + 3.9).state == 'red'
    assert tl.phase_at(t0 + 1 * 93.1 + 34.8 + 1.0).state == 'green'  # cycle 1 untouched


def test_time_trigger_fires_at_anchor_plus_trigger_time():
    gen = SpatGenerator(SignalPlan(), ExtensionConfig(mode='time', red_extension_s=2.0,
                                                      trigger_time_s=20.0),
                        GeneratorConfig(anchor_mode='absolute', cycle_start=START), START)
    doc0 = gen.document(START)
    assert doc0.group().events[0].max_end == pytest.approx(START + 40.8)
    assert gen.document(START + 20.0 - MS).revision == 0
    doc = gen.document(START + 20.0)
    assert doc.revision == 1
    assert gen.actuator.fired[0].trigger_time == START + 20.0
    assert doc.group().events[0].likely_end == pytest.approx(START + 36.8)
    assert {gen.document(START + 20.0 + k).revision for k in range(300)} == {1}
    assert len(gen.actuator.fired) == 1


def test_time_trigger_repeat_fires_once_per_cycle():
    gen = SpatGenerator(SignalPlan(), ExtensionConfig(mode='time', red_extension_s=2.0,
                                                      trigger_time_s=10.0, repeat=True),
                        GeneratorConfig(anchor_mode='absolute', cycle_start=0.0), 0.0)
    for k in range(0, 3800):  # 380 s: triggers at 10, 105.1, 200.2 and 295.3 s
        gen.document(k * 0.1)
    fired = gen.actuator.fired
    assert [f.cycle for f in fired] == [0, 1, 2, 3]
    assert [f.trigger_time for f in fired] == pytest.approx([10.0, 105.1, 200.2, 295.3])
    assert gen.revision == 4


def test_trigger_none_publishes_no_bound_and_never_changes():
    gen = make(mode='none')
    docs = run_drive(gen)
    assert not gen.actuator.fired
    assert all(e.max_end == e.likely_end for d in docs for e in d.group().events)


def test_vehicle_first_seen_past_the_trigger_point_never_fires():
    gen = make()
    gen.document(START)
    assert gen.document(START).group().events[0].max_end > gen.document(
        START).group().events[0].likely_end
    for sample in odom_drive(START, 120.0, 5.0, until_s=170.0):
        gen.on_odom(sample)
    doc = gen.document(START + 12.0)
    assert not gen.actuator.fired
    assert all(e.max_end == e.likely_end for e in doc.group().events)


def test_distance_repeat_rearms_on_a_new_pass():
    gen = make(repeat=True)
    for sample in odom_drive(START, -1.0, 10.0, until_s=120.0):
        gen.on_odom(sample)
    for sample in odom_drive(START + 50.0, -1.0, 10.0, until_s=120.0):
        gen.on_odom(sample)
    assert len(gen.actuator.fired) == 2


def test_extension_beyond_its_bound_is_refused():
    with pytest.raises(ActuationError) as info:
        ExtensionConfig(red_extension_s=8.0, max_extension_s=6.0)
    assert info.value.field == 'red_extension_s'
    with pytest.raises(ActuationError):
        ExtensionConfig(mode='sometimes')
    with pytest.raises(ActuationError):
        ExtensionConfig(trigger_distance_m=-1.0)


@settings(max_examples=25, deadline=None, database=None)
@given(v=st.floats(min_value=2.0, max_value=15.0), s_start=st.floats(min_value=-30.0,
                                                                       max_value=-0.5),
       extension=st.sampled_from([0.0, 2.0, 4.0, 6.0]), dt=st.sampled_from([0.01, 0.02, 0.05]))
def test_any_steady_drive_anchors_and_triggers_to_the_millisecond(v, s_start, extension, dt):
    gen = make(extension=extension)
    docs, next_tick = [], START
    for sample in odom_drive(START, s_start, v, dt=dt, until_s=170.0):
        gen.on_odom(sample)
        while next_tick <= sample.t:
            docs.append(gen.document(next_tick))
            next_tick += 0.5
    t0 = START - s_start / v
    assert gen.entry.fixed and abs(gen.timeline.anchor - t0) <= MS
    assert len(gen.actuator.fired) == 1
    assert abs(gen.actuator.fired[0].trigger_time - (t0 + 110.0 / v)) <= MS
    # a 0 s extension only narrows the red's end: no revision (eco_common.spat_revision)
    assert len([c for c in gen.changes if c.extension is not None]) == (extension > 0)
    for doc in docs:
        events = doc.group().events
        assert events[0].start <= doc.stamp < events[0].likely_end
        assert events[-1].likely_end >= doc.stamp + 2 * 93.1 - 1e-6
        assert decode(encode(doc)) == doc
