import numpy as np
import pytest
from eco_common.trajectory import EgoState
from eco_planner_pkg.cubic import Cubic, line_cubic, release_speed
from eco_planner_pkg.plugin_api import PlannerLimits, SignalView
from eco_planner_pkg.plugins.analytical import analytical_plan
from eco_planner_pkg.profiles import (
    Kinematic,
    Profile,
    decel_for_distance,
    speed_change,
    stop_segments,
)
from eco_planner_pkg.scenarios import reference_spat
from hypothesis import given, settings
from hypothesis import strategies as st

from eco_planner_pkg import arrival as arr

LIM = PlannerLimits()


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(v0=st.floats(0, 11), a0=st.floats(-2, 2), vt=st.floats(0, 11))
def test_speed_change_reaches_target_within_bounds(v0, a0, vt):
    prof = Profile(0.0, Kinematic(0.0, v0, a0), speed_change(v0, a0, vt, 2.0, 2.0, 0.5))
    end = prof.end_state
    assert end.v == pytest.approx(vt, abs=1e-6)
    assert end.a == pytest.approx(0.0, abs=1e-9)
    for seg in prof.segments:
        assert abs(seg.jerk) <= 0.5 + 1e-12
    for k in prof.knot_states:
        assert -2 - 1e-9 <= k.a <= 2 + 1e-9


@settings(max_examples=100, deadline=None, derandomize=True, database=None)
@given(v0=st.floats(0.5, 11), a0=st.floats(-1, 1), d=st.floats(1, 150))
def test_decel_for_distance_stops_at_the_distance(v0, a0, d):
    decel = decel_for_distance(v0, a0, d, 0.05, 2.0, 0.5)
    if decel is None:  # even the strongest jerk-limited stop overshoots
        stop = Profile(0.0, Kinematic(0.0, v0, a0), stop_segments(v0, a0, 2.0, 0.5))
        assert stop.end_state.s > d
        return
    stop = Profile(0.0, Kinematic(0.0, v0, a0), stop_segments(v0, a0, decel, 0.5))
    assert stop.end_state.v == pytest.approx(0.0, abs=1e-6)
    assert stop.end_state.s <= d + 1e-6
    if decel > 0.05 + 1e-6:  # not limited by the gentlest deceleration: exact
        assert stop.end_state.s == pytest.approx(d, abs=1e-4)


def test_reference_experiment_arrival():
    plan = arr.plan_arrival(EgoState(0.0, 5.0, 0.0), SignalView(reference_spat()), LIM, 0.0)
    # jerk-limited 5 -> 10 m/s: peak a = sqrt(2.5), 2 ramps of sqrt(2.5)/0.5 s, 7.5 m/s mean
    ramp = 2 * 2.5 ** 0.5 / 0.5
    expected_t_e = ramp + (160.0 - 7.5 * ramp) / 10.0
    assert plan.t_e == pytest.approx(expected_t_e, abs=1e-6)
    assert plan.v_e == pytest.approx(10.0)
    assert plan.case == arr.CUBIC and plan.t_p == pytest.approx(34.8) and plan.v_p == 10.0
    assert plan.t_c > plan.t_p
    # at t_c the single cubic just reaches zero speed
    lo, _ = Cubic.between(0.0, plan.t_c, 0.0, 5.0, 160.0, 10.0).speed_range()
    assert lo == pytest.approx(0.0, abs=1e-3)


def test_red_extension_and_conservative_mode_move_the_arrival():
    ego = EgoState(100.0, 6.0, 0.0)
    ext = arr.plan_arrival(ego, SignalView(reference_spat(red_extension=4.0)), LIM, 28.0)
    assert ext.t_p == pytest.approx(38.8)
    cons = arr.plan_arrival(ego, SignalView(reference_spat(), conservative=True), LIM, 28.0)
    assert cons.t_p == pytest.approx(40.8)


def test_cases_cruise_stop_hold_passed():
    green_now = reference_spat(t0=-40.0)
    assert arr.plan_arrival(EgoState(0.0, 10.0), SignalView(green_now), LIM, 0.0).case == arr.CRUISE
    long_red = reference_spat(t0=0.0)
    near = EgoState(150.0, 3.0, 0.0)
    assert arr.plan_arrival(near, SignalView(long_red), LIM, 1.0).case == arr.STOP
    assert arr.plan_arrival(near, SignalView.unavailable(), LIM, 1.0).case == arr.HOLD
    assert arr.plan_arrival(EgoState(161.0, 3.0), SignalView(long_red), LIM, 1.0).case == arr.PASSED


def test_permissive_green_is_accepted_as_go():
    # eco_spat/1 carries protected and permissive green both as 'green'
    plan = arr.plan_arrival(EgoState(0.0, 10.0), SignalView(reference_spat(t0=-40.0)), LIM, 0.0)
    assert plan.window is not None and plan.window.state == 'green'


def test_earliest_arrival_with_a_vanishing_acceleration():
    # regression: a ramp ending at a ~1e-17 m/s² acceleration made the held-acceleration
    # quadratic cancel catastrophically (t_e came out 0.5 s for 158 m)
    for a in (-0.1, -1e-3, 1e-3, 0.05):
        plan = arr.plan_arrival(EgoState(2.0, 10.0, a), SignalView(reference_spat()), LIM, 0.2)
        assert plan.t_e == pytest.approx(0.2 + 158.0 / 10.0, abs=0.05)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(v=st.floats(0, 11), a=st.floats(-2, 2), vt=st.floats(0, 10))
def test_physical_start_never_needs_a_negative_speed(v, a, vt):
    v0, a0 = arr.physical_start(v, a, LIM)
    prof = Profile(0.0, Kinematic(0.0, v0, a0), speed_change(v0, a0, vt, 2.0, 2.0, 0.5))
    _, speeds, _ = prof.evaluate(np.linspace(0.0, prof.end_time + 1.0, 400))
    assert speeds.min() >= -1e-9


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(now=st.floats(0.0, 40.0), s=st.floats(0.0, 159.0), v=st.floats(0.0, 11.0),
       a=st.floats(-1.5, 1.5), red_extension=st.sampled_from([0.0, 2.0, 4.0, 6.0]))
def test_the_analytical_plan_stays_in_bounds_beyond_the_line(now, s, v, a, red_extension):
    """A cubic arriving after the earliest arrival ends accelerating; the change to v_exp
    beyond the line then first gains a(T)² / 2j. Before line_cubic, 14 % of these states
    (567 of 4,000 drawn so) gave a 'cubic' plan up to 12.7 m/s, flagged out of bounds."""
    ego = EgoState(s, v, a)
    plan = analytical_plan(ego, SignalView(reference_spat(red_extension=red_extension)), now,
                           LIM)
    v0, a0 = arr.physical_start(v, a, LIM)
    if v0 + max(a0, 0.0) ** 2 / (2 * LIM.jerk) > LIM.v_max:
        return  # the start itself overshoots whatever the plan does (flag_if_out_of_bounds)
    assert 'bounds_unreachable' not in plan.meta['status'], plan.meta['status']
    assert plan.v.max() <= LIM.v_max + 1e-6


def test_line_cubic_lowers_the_arrival_speed_just_enough():
    # (s, v, a) at t = 11.08 s of the reference SPaT: the cubic to the green at 10 m/s
    # ends at +1.03 m/s², whose release beyond the line reaches 11.06 m/s > v_max
    now, x0, v0 = 11.08, 25.5, 10.7
    plan = arr.plan_arrival(EgoState(x0, v0, 0.0), SignalView(reference_spat()), LIM, now)
    assert plan.case == arr.CUBIC and plan.v_p == pytest.approx(10.0)
    T = plan.t_p - now
    direct = Cubic.between(now, T, x0, v0, 160.0, plan.v_p)
    jerk = LIM.jerk
    assert direct.feasible(LIM) and release_speed(direct, jerk) > LIM.v_max
    capped = line_cubic(now, T, x0, v0, 160.0, plan.v_p, LIM)
    _, v_end, a_end = capped.evaluate([plan.t_p])
    assert v_end[0] < plan.v_p and a_end[0] > 0
    # the highest such speed: its release is exactly v_max, and the release it predicts is
    # the peak of the real continuation (speed_change from the cubic's end)
    assert release_speed(capped, jerk) == pytest.approx(LIM.v_max, abs=1e-9)
    after = Profile(plan.t_p, Kinematic(160.0, float(v_end[0]), float(a_end[0])),
                    speed_change(float(v_end[0]), float(a_end[0]), LIM.v_exp, LIM.a_max,
                                 -LIM.a_min, jerk))
    peak = after.evaluate(np.linspace(plan.t_p, after.end_time, 2001))[1].max()
    assert peak == pytest.approx(LIM.v_max, abs=1e-6)
    # a cubic that needs no cap is returned as asked
    assert line_cubic(0.0, 34.8, 0.0, 5.0, 160.0, 10.0, LIM) == Cubic.between(
        0.0, 34.8, 0.0, 5.0, 160.0, 10.0)
