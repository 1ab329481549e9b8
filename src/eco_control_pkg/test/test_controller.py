"""The controller core: control law, delay compensation, modes, anti-windup, safety rules."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from dbw_can_bridge.vehicle_model import load_vehicle_params
from eco_common.trajectory import EgoState, Trajectory
from eco_control_pkg.controller import LongitudinalController, Mode
from eco_control_pkg.parameters import controller_config, load_tracker_yaml, make_pedal_map
from eco_control_pkg.pedal_map import ModelPedalMap
from eco_control_pkg.safety import (
    RedPhase,
    SafetyLimits,
    predicted_stop_position,
    stop_line_overshoot,
)
from hypothesis import given, settings
from hypothesis import strategies as st

VALUES = load_tracker_yaml()
CONFIG = controller_config(VALUES)
PARAMS = load_vehicle_params('default')
DT = CONFIG.control_period_s


def controller(**changes) -> LongitudinalController:
    return LongitudinalController(replace(CONFIG, **changes), ModelPedalMap(PARAMS))


def ramp_plan(t0: float, s0: float, v: float, a: float = 0.0, horizon: float = 20.0,
              stamp: float | None = None) -> Trajectory:
    t = np.arange(0.0, horizon, 0.1)
    vel = np.maximum(v + a * t, 0.0)
    s = s0 + np.concatenate(([0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * 0.1)))
    acc = np.where(vel > 0, a, 0.0)
    return Trajectory.from_arrays(t + t0, s, vel, acc, t0 if stamp is None else stamp)


def test_feed_forward_is_the_planned_acceleration_at_now_plus_the_delay():
    gains = replace(CONFIG.gains, kp_s=0.0, kp_v=0.0, ki_s=0.0)
    c = controller(gains=gains)
    t = np.arange(0.0, 10.0, 0.1)
    a = np.where(t < 5.0, 0.0, 1.0)  # a step at 5 s
    v = 5.0 + np.cumsum(a) * 0.1
    plan = Trajectory.from_arrays(t, 5.0 * t, v, a, 0.0)
    tau = CONFIG.delay_compensation_s
    state = EgoState(s=10.0, v=5.0, stamp=0.0)
    c.step(0.0, state, plan)  # engage (s >= 0)
    before = c.step(4.75 - tau, replace(state, stamp=4.75 - tau), replace(plan, stamp=4.7 - tau))
    after = c.step(5.05 - tau, replace(state, stamp=5.05 - tau), replace(plan, stamp=5.0 - tau))
    assert before.a_cmd == pytest.approx(0.0, abs=1e-9)
    assert after.a_cmd == pytest.approx(plan.sample(5.05).a, abs=1e-9)
    assert after.a_ref == pytest.approx(plan.sample(5.05 - tau).a)  # reported at now


def test_position_and_speed_errors_push_the_right_way():
    c = controller()
    plan = ramp_plan(0.0, 0.0, 5.0)
    behind = c.step(0.0, EgoState(s=-0.0 + 0.0, v=4.0, stamp=0.0), replace(plan, s=plan.s + 1))
    assert behind.mode is Mode.TRACKING and behind.a_cmd > 1.0
    c2 = controller()
    ahead = c2.step(0.0, EgoState(s=1.0, v=6.0, stamp=0.0), plan)
    assert ahead.a_cmd < -1.0 and ahead.e_s < 0 and ahead.e_v < 0


def test_entry_speed_is_held_before_engage_s():
    c = controller()
    slow = c.step(0.0, EgoState(s=-10.0, v=4.0, stamp=0.0), None)
    assert slow.mode is Mode.HOLD_ENTRY_SPEED and slow.a_cmd > 0 and slow.v_ref == 5.0
    assert not c.engaged
    c.step(0.02, EgoState(s=0.01, v=5.0, stamp=0.02), ramp_plan(0.0, 0.0, 5.0))
    assert c.engaged


def test_integral_is_clamped_and_frozen_in_saturation_and_at_standstill():
    c = controller()
    plan = ramp_plan(0.0, 100.0, 20.0)  # 100 m ahead: a_cmd saturates at a_max
    for k in range(500):
        now = k * DT
        out = c.step(now, EgoState(s=0.0, v=5.0, stamp=now), replace(plan, stamp=now))
        assert out.a_cmd <= CONFIG.a_max
    assert c._integral == 0.0  # conditional integration: never wound into the saturation
    c = controller()
    plan = ramp_plan(0.0, 1.0, 5.0)  # 1 m ahead, small error: integrates up to the clamp
    limit = CONFIG.gains.integral_limit / CONFIG.gains.ki_s
    for k in range(3000):
        now = k * DT
        c.step(now, EgoState(s=now * 5.0, v=5.0, stamp=now), replace(plan, stamp=now))
    assert 0.0 < c._integral <= limit + 1e-9
    c = controller()
    stopped = ramp_plan(0.0, 0.3, 0.0)
    for k in range(500):
        now = k * DT
        c.step(now, EgoState(s=0.0, v=0.0, stamp=now), replace(stopped, stamp=now))
    assert c._integral == 0.0  # no integration at standstill


def test_standstill_hold_and_release_on_go():
    c = controller()
    plan = Trajectory.from_arrays([0.0, 10.0, 10.1, 30.0], [5.0, 5.0, 5.0, 105.0],
                                  [0.0, 0.0, 0.5, 10.0], [0.0, 0.0, 0.5, 0.5], 0.0)
    state = EgoState(s=5.0, v=0.0)
    modes = []
    for k in range(int(11.0 / DT)):
        now = k * DT
        out = c.step(now, replace(state, stamp=now), replace(plan, stamp=now))
        modes.append(out.mode)
        if out.mode is Mode.STOPPED_HOLD:
            assert out.brake_decel > 0 and out.throttle_pct == 0
    assert modes[5] is Mode.STOPPED_HOLD
    release = modes.index(Mode.TRACKING)
    # Released within the delay compensation ahead of the planned go at 10 s.
    assert 10.0 - CONFIG.delay_compensation_s - 2 * DT <= release * DT <= 10.0
    assert out.throttle_pct > 0 or out.brake_decel < CONFIG.stop.hold_brake_decel


def test_stale_plan_brakes_at_the_emergency_decel_and_reports_an_error():
    c = controller()
    plan = ramp_plan(0.0, 0.0, 8.0)
    out = None
    for k in range(int(1.5 / DT)):
        now = k * DT
        out = c.step(now, EgoState(s=8.0 * now, v=8.0, stamp=now), plan)  # never refreshed
        if now <= CONFIG.safety.plan_timeout_s:
            assert out.mode is Mode.TRACKING
    assert out.mode is Mode.EMERGENCY_STOP and 'plan stale' in out.error
    assert out.brake_decel == pytest.approx(CONFIG.emergency_decel)
    assert out.throttle_pct == 0.0


def test_lost_or_stale_state_brakes_and_resumes_only_once_stopped():
    c = controller()
    plan = ramp_plan(0.0, 0.0, 8.0)
    c.step(0.0, EgoState(s=0.0, v=8.0, stamp=0.0), plan)
    lost = c.step(0.02, None, replace(plan, stamp=0.02))
    assert lost.mode is Mode.EMERGENCY_STOP and 'state lost' in lost.error
    old = EgoState(s=0.0, v=8.0, stamp=0.0)
    stale = c.step(0.5, old, replace(plan, stamp=0.5))
    assert stale.mode is Mode.EMERGENCY_STOP and 'stale' in stale.error
    moving = c.step(0.52, EgoState(s=2.0, v=6.0, stamp=0.52), replace(plan, stamp=0.52))
    assert moving.mode is Mode.EMERGENCY_STOP  # latched until the vehicle has stopped
    resumed = c.step(0.6, EgoState(s=3.0, v=0.0, stamp=0.6), replace(plan, stamp=0.6))
    assert resumed.mode is Mode.TRACKING


def test_tracking_error_above_the_threshold_is_an_error_at_control_rate():
    c = controller()
    plan = ramp_plan(0.0, 0.0, 5.0)
    ok = c.step(0.0, EgoState(s=0.0, v=5.0, stamp=0.0), plan)
    assert not ok.is_error
    far = c.step(0.02, EgoState(s=-3.5 + 0.1, v=5.0, stamp=0.02), replace(plan, stamp=0.02))
    assert far.is_error and 'tracking error' in far.error


def test_overshoot_prediction():
    lim = SafetyLimits(stop_line=160.0, comfort_brake_decel=3.0, overshoot_tolerance_m=0.5)
    assert predicted_stop_position(100.0, 6.0, 3.0) == pytest.approx(106.0)
    red = RedPhase(until=30.0)
    # 10 m/s at 150 m: stops at 166.7 > 160.5 and arrives after 1 s, long before green.
    assert 'overshoot' in stop_line_overshoot(10.0, 150.0, 10.0, red, lim)
    assert stop_line_overshoot(10.0, 140.0, 10.0, red, lim) == ''  # stops at 156.7
    assert stop_line_overshoot(10.0, 150.0, 10.0, None, lim) == ''  # not red
    assert stop_line_overshoot(10.0, 150.0, 10.0, RedPhase(until=10.5), lim) == ''  # green first
    assert stop_line_overshoot(10.0, 161.0, 10.0, red, lim) == ''  # past the line


def test_controller_raises_the_overshoot_error_on_red():
    c = controller()
    plan = ramp_plan(0.0, 150.0, 10.0)
    out = c.step(0.0, EgoState(s=150.0, v=10.0, stamp=0.0), plan, RedPhase(until=20.0))
    assert out.is_error and 'overshoot' in out.error


def test_calibrated_map_configuration_drives_the_controller():
    c = LongitudinalController(CONFIG, make_pedal_map({**VALUES, 'pedal_map': 'calibrated'}))
    out = c.step(0.0, EgoState(s=-10.0, v=4.0, stamp=0.0), None)
    assert out.throttle_pct > 0


plans = st.lists(st.tuples(st.floats(0.05, 2.0), st.floats(-50, 300), st.floats(0, 20),
                           st.floats(-5, 5)), min_size=1, max_size=12)
states = st.lists(st.tuples(st.floats(-20, 300), st.floats(0, 25), st.floats(-8, 4),
                            st.floats(0.0, 0.3), st.booleans(), st.floats(0.0, 0.8)),
                  min_size=1, max_size=60)


@settings(max_examples=200, deadline=None, database=None)
@given(plans, states)
def test_pedals_never_both_non_zero_and_rates_within_limits(plan_points, state_seq):
    """Whatever the reference and the state, the outputs obey the actuator rules."""
    times = np.cumsum([p[0] for p in plan_points])
    plan = Trajectory.from_arrays(times, [p[1] for p in plan_points],
                                  [p[2] for p in plan_points], [p[3] for p in plan_points], 0.0)
    c = controller()
    lim = CONFIG.pedals
    prev_t, prev_b = 0.0, 0.0
    now = 0.0
    for s, v, a, state_age, have_plan, plan_age in state_seq:
        dt = DT
        now += dt
        state = EgoState(s=s, v=v, a=a, stamp=now - state_age)
        out = c.step(now, state, replace(plan, stamp=now - plan_age) if have_plan else None)
        assert out.throttle_pct == 0.0 or out.brake_decel == 0.0
        assert 0.0 <= out.throttle_pct <= 100.0 and 0.0 <= out.brake_decel <= 8.0
        tol = 1e-9
        assert out.throttle_pct - prev_t <= lim.throttle_rate_up * dt + tol
        assert prev_t - out.throttle_pct <= lim.throttle_rate_down * dt + tol
        assert out.brake_decel - prev_b <= lim.brake_rate_up * dt + tol
        assert prev_b - out.brake_decel <= lim.brake_rate_down * dt + tol
        assert CONFIG.a_min - 1e-9 <= out.a_cmd <= CONFIG.a_max + 1e-9 or \
            out.mode in (Mode.EMERGENCY_STOP, Mode.STOPPED_HOLD)
        prev_t, prev_b = out.throttle_pct, out.brake_decel


def test_a_late_first_plan_costs_an_entry_speed_hold_not_a_stop():
    c = controller()
    timeout = CONFIG.safety.plan_timeout_s
    out = c.step(0.0, EgoState(s=0.5, v=5.0, stamp=0.0), None)
    assert c.engaged and out.mode is Mode.HOLD_ENTRY_SPEED
    out = c.step(timeout - 0.02, EgoState(s=3.0, v=5.0, stamp=timeout - 0.02), None)
    assert out.mode is Mode.HOLD_ENTRY_SPEED
    out = c.step(timeout + 0.02, EgoState(s=3.2, v=5.0, stamp=timeout + 0.02), None)
    assert out.mode is Mode.EMERGENCY_STOP and 'no plan' in out.error


def test_gains_change_at_runtime_but_the_delay_pipe_does_not():
    c = controller()
    plan = ramp_plan(0.0, 1.0, 5.0)
    before = c.step(0.0, EgoState(s=0.0, v=5.0, stamp=0.0), plan).a_cmd
    c.reconfigure(replace(CONFIG, gains=replace(CONFIG.gains, kp_s=2 * CONFIG.gains.kp_s)))
    c.reset()
    after = c.step(0.0, EgoState(s=0.0, v=5.0, stamp=0.0), plan).a_cmd
    assert after > before
    with pytest.raises(ValueError, match='fixed at start-up'):
        c.reconfigure(replace(CONFIG, delay_compensation_s=0.5))
