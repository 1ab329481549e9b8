"""The vehicle ahead: prediction, wire format, acceptance and loss (eco_common.lead)."""
import math

import numpy as np
import pytest
from eco_common.lead import (
    FRESH,
    LEAD_LOST_DECEL,
    LOST,
    MAX_POINTS,
    NONE,
    LeadError,
    LeadInput,
    LeadPrediction,
    LeadSample,
    LeadTrack,
    lead_problem,
    lead_to_msg,
    msg_to_lead,
    predict,
)


def test_the_default_prediction_brakes_to_a_stop_and_never_reverses():
    p = predict(50.0, 10.0, -4.0, 4.6, 100.0, horizon_s=10.0)
    assert p.stamp == 100.0 and p.end_time == pytest.approx(110.0)
    assert p.at(100.0) == (50.0, 10.0)
    s_stop = 50.0 + 10.0 ** 2 / (2 * 4.0)
    assert p.at(102.5) == pytest.approx((s_stop, 0.0))
    assert p.at(109.0) == pytest.approx((s_stop, 0.0))
    assert p.at(200.0) == pytest.approx((s_stop, 0.0))     # beyond: its last speed held
    assert np.all(np.diff(p.s) >= 0) and np.all(p.v >= 0)
    cruising = predict(0.0, 5.0, 0.0, 4.6, 0.0, horizon_s=2.0)
    assert cruising.positions([1.0, 4.0]) == pytest.approx([5.0, 20.0])


def test_the_wire_format_round_trips_rear_front_and_prediction():
    p = predict(30.0, 8.0, -1.0, 12.0, 1234.5)
    back = msg_to_lead(lead_to_msg(p))
    assert back.length == pytest.approx(12.0)
    assert np.allclose(back.t, p.t, atol=1e-9) and np.allclose(back.s, p.s)
    assert np.allclose(back.v, p.v) and np.allclose(back.a, p.a)
    free = lead_to_msg(None, 1234.5)
    assert free.points == [] and msg_to_lead(free) is None


@pytest.mark.parametrize('mutate, reason', [
    (lambda m: setattr(m.header, 'frame_id', 'map'), "lead frame 'map'"),
    (lambda m: setattr(m, 'joint_names', ['s']), 'lead joint_names'),
    (lambda m: setattr(m.points[3], 'positions', [1.0]), 'lead point 3'),
    (lambda m: setattr(m.points[2], 'positions', [40.0, 60.0]), 'lead length'),
])
def test_a_message_not_in_the_format_is_refused_with_its_reason(mutate, reason):
    msg = lead_to_msg(predict(30.0, 8.0, 0.0, 4.6, 10.0))
    mutate(msg)
    with pytest.raises(LeadError, match=reason):
        msg_to_lead(msg)


def _lead(**change) -> LeadPrediction:
    p = predict(30.0, 8.0, 0.0, 4.6, 10.0)
    fields = {'t': p.t.copy(), 's': p.s.copy(), 'v': p.v.copy(), 'a': p.a.copy(),
              'length': p.length}
    for key, fn in change.items():
        fields[key] = fn(fields[key])
    return LeadPrediction(**fields)


def _set(i, value):
    def fn(arr):
        arr = arr.copy()
        arr[i] = value
        return arr
    return fn


@pytest.mark.parametrize('lead, kwargs, reason', [
    (_lead(s=_set(0, math.nan)), {}, 'lead s is not finite'),
    (_lead(v=_set(4, math.inf)), {}, 'lead v is not finite'),
    (_lead(length=lambda x: 0.0), {}, 'lead length 0.0 m outside'),
    (_lead(length=lambda x: 80.0), {}, 'lead length 80.0 m outside'),
    (_lead(t=_set(5, 9.0)), {}, 'lead prediction times not increasing'),
    (_lead(v=_set(5, -1.0)), {}, 'lead speed -1.00 m/s < 0'),
    (_lead(s=_set(5, 0.0)), {}, 'lead prediction goes backwards'),
    (_lead(), {'ego_s': 31.0}, 'lead rear 30.00 m is behind the ego front 31.00 m'),
    (_lead(), {'now': 9.0}, 'lead stamp 1.00 s in the future'),
])
def test_a_lead_that_cannot_be_a_vehicle_ahead_is_rejected_with_a_reason(lead, kwargs, reason):
    assert lead_problem(lead, **kwargs).startswith(reason)


def test_a_huge_prediction_is_refused_before_it_is_read():
    p = predict(30.0, 8.0, 0.0, 4.6, 0.0, horizon_s=(MAX_POINTS + 5) * 0.01, dt=0.01)
    with pytest.raises(LeadError, match='at most 1000'):
        msg_to_lead(lead_to_msg(p))


def test_a_lost_lead_is_assumed_braking_at_its_limit_never_free_road():
    leads = LeadInput(timeout_s=0.5)
    assert leads.assumed(0.0).status == NONE
    assert leads.on_lead(predict(40.0, 10.0, 0.0, 4.6, 100.0), 100.0, ego_s=20.0) == ''
    assert leads.assumed(100.4).status == FRESH
    lost = leads.assumed(101.0)      # not reported for 1 s
    assert lost.status == LOST and leads.losses == 1
    # the last measured state braking at the limit from its stamp: stopping 6.25 m on
    assert lost.lead.stamp == 100.0 and lost.lead.a[0] == -LEAD_LOST_DECEL
    assert lost.lead.at(105.0) == pytest.approx((40.0 + 100 / (2 * LEAD_LOST_DECEL), 0.0))
    assert leads.assumed(1000.0).status == LOST     # and it stays there: no free road
    # the phantom is made once per loss, not at every tick while the lead stays lost
    assert leads.assumed(1000.0).lead is lost.lead
    # a new report replaces the phantom
    leads.on_lead(predict(90.0, 10.0, 0.0, 4.6, 1000.0), 1000.0)
    assert leads.assumed(1000.1).status == FRESH
    again = leads.assumed(1002.0)   # lost again: the phantom of the new last state
    assert again.status == LOST and leads.losses == 2 and again.lead.s[0] == 90.0


def test_a_rejected_report_changes_nothing_and_the_lead_then_ages_into_lost():
    leads = LeadInput(timeout_s=0.5)
    leads.on_lead(predict(40.0, 10.0, 0.0, 4.6, 100.0), 100.0, ego_s=20.0)
    assert leads.on_lead(_lead(s=_set(0, math.nan)), 100.2, ego_s=20.0) == \
        'lead s is not finite'
    assert leads.on_lead(predict(10.0, 10.0, 0.0, 4.6, 100.3), 100.3, ego_s=20.0).startswith(
        'lead rear 10.00 m is behind')
    assert leads.rejected == 2 and leads.last_rejection.startswith('lead rear')
    assert leads.assumed(100.4).lead.stamp == 100.0     # the accepted one, fresh
    assert leads.assumed(100.7).status == LOST


def test_free_road_needs_uninterrupted_reports_for_clear_after_s():
    leads = LeadInput(timeout_s=0.5, clear_after_s=1.0)
    leads.on_lead(predict(40.0, 10.0, 0.0, 4.6, 100.0), 100.0)
    leads.on_lead(None, 100.1)                     # the lead vanishes from the reports
    assert leads.assumed(100.2).status == LOST     # not gone: braking at its limit
    leads.on_lead(None, 100.6)
    assert leads.assumed(101.05).status == LOST
    assert leads.assumed(101.1).status == NONE     # 1 s of free-road reports


def test_the_track_holds_each_sample_at_its_speed_and_ends_after_the_hold():
    track = LeadTrack([LeadSample(1.0, 10.0, 2.0, 0.0, 4.6), LeadSample(0.0, 8.0, 2.0, 0.0, 4.6)])
    assert track.at(-0.1) is None
    assert track.at(0.5) == pytest.approx((9.0, 2.0))
    assert track.at(1.25) == pytest.approx((10.5, 2.0))
    assert track.at(2.0) is None          # older than the hold: no lead
