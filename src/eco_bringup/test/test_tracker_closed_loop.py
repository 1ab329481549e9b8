"""Closed-loop acceptance of the tracker core against the dbw_can_bridge vehicle model (no ROS).

Here, not in eco_control_pkg: the plans come from the real planners, and the tracker
package does not import the planner (docs/ARCHITECTURE.md, package DAG).

Plans: the optimization planner's nominal scenario-1 plan (0 m at 5 m/s as the 34.8 s red
begins; it arrives at the stop line at 34.8 s with 10 m/s), and the stop-and-go planner's
plan of the same scenario for the planned red stop. Both are made once at t0 and reissued
every 0.1 s with a fresh stamp, as a rolling-horizon planner whose plans do not change.
The run starts at s = -10 m with 5 m/s: entry-speed hold, then tracking from s = 0.
"""
from __future__ import annotations

import numpy as np
import pytest
from dbw_can_bridge.vehicle_model import Disturbances, LongitudinalVehicle, load_vehicle_params
from eco_bringup.tracker_bench import scenario1_planner_plan
from eco_control_pkg.closed_loop import ReissuedPlan, run_closed_loop
from eco_control_pkg.controller import Mode
from eco_control_pkg.parameters import load_tracker_yaml, make_controller
from eco_control_pkg.reference_plans import RED_S, STOP_LINE

PARAMS = load_vehicle_params('default')
VALUES = load_tracker_yaml()
WINDOW_S = 45.0  # evaluated from t0 on: the approach, the crossing and 10 s beyond
RUN_UP_S = 2.1   # -10 m at 5 m/s, plus margin


@pytest.fixture(scope='module')
def eco_plan():
    return scenario1_planner_plan('optimization')


@pytest.fixture(scope='module')
def red_stop_plan():
    plan = scenario1_planner_plan('stop_and_go')
    assert plan.meta['case'] == 'stop' and plan.v.min() == 0.0  # a planned stop on red
    return plan


def drive(plan, extra_delay_s=0.0, values=VALUES, **kwargs):
    controller = make_controller(values)
    vehicle = LongitudinalVehicle(PARAMS, Disturbances(extra_delay_s=extra_delay_s))
    log = run_closed_loop(controller, vehicle, ReissuedPlan(lambda _state: plan),
                          RUN_UP_S + WINDOW_S, **kwargs)
    return log


def errors(log):
    m = log.tracking_mask() & (log.t <= log.t0 + WINDOW_S)
    return (log.s - log.s_ref)[m], (log.v - log.v_ref)[m], log.t[m] - log.t0


def test_nominal_scenario1_plan_is_tracked_within_the_rmse_targets(eco_plan):
    log = drive(eco_plan)
    e_s, e_v, _ = errors(log)
    rmse_s, rmse_v = np.sqrt(np.mean(e_s ** 2)), np.sqrt(np.mean(e_v ** 2))
    assert rmse_s <= 0.3 and rmse_v <= 0.2, (rmse_s, rmse_v)
    # Tuned figures (docs/packages/eco_control_pkg.md): 0.04 m and 0.02 m/s; a regression
    # to several times that fails here even though it would meet the acceptance bound.
    assert rmse_s < 0.1 and rmse_v < 0.06, (rmse_s, rmse_v)
    assert Mode.HOLD_ENTRY_SPEED in log.modes and not any(log.errors)
    assert abs(log.t0 - 2.0) < 0.1  # entry speed held: -10 m to 0 at 5 m/s


def test_with_0_3_s_extra_actuator_delay_the_error_stays_bounded_and_decays(eco_plan):
    log = drive(eco_plan, extra_delay_s=0.3)
    e_s, e_v, t = errors(log)
    assert np.sqrt(np.mean(e_s ** 2)) <= 0.2  # measured 0.11 m
    assert np.max(np.abs(e_s)) <= 0.75         # measured 0.49 m (launch to 10 m/s at 35 s)
    assert np.max(np.abs(e_v)) <= 0.75         # measured 0.48 m/s
    # No oscillation growth: once the plan settles to a cruise, the error dies out.
    peak = np.max(np.abs(e_s))
    tail = np.abs(e_s[t >= WINDOW_S - 5.0])
    assert tail.max() <= 0.25 * peak and tail.max() < 0.1, (tail.max(), peak)
    speed_sign_flips = np.count_nonzero(np.diff(np.sign(e_v[t >= WINDOW_S - 5.0])) != 0)
    tail_v = np.abs(e_v[t >= WINDOW_S - 5.0]).max()
    assert tail_v < 0.05 or speed_sign_flips <= 2, (tail_v, speed_sign_flips)
    assert not any(log.errors)


@pytest.mark.parametrize('extra_delay_s, bound', [(0.0, 0.5), (0.3, 0.5)])
def test_planned_red_stop_does_not_overshoot_the_stop_line(red_stop_plan, extra_delay_s, bound):
    log = drive(red_stop_plan, extra_delay_s=extra_delay_s)
    before_green = log.t < log.t0 + RED_S
    overshoot = np.max(log.s[before_green]) - STOP_LINE
    assert overshoot <= bound, overshoot  # measured -0.01 m nominal, -0.25 m with 0.3 s
    stopped = np.array([m is Mode.STOPPED_HOLD for m in log.modes])
    assert stopped.any()
    assert np.all(log.v[stopped] < VALUES['standstill_speed'])
    assert np.all(log.brake[stopped] > 0)  # the brake holds the car at standstill
    entries = np.count_nonzero(np.diff(stopped.astype(int)) == 1)
    assert entries == 1  # one stop, one hold: no chatter between hold and go
    assert np.all(log.throttle[stopped] == 0.0)
    # ... and released on go: it moves again within 1 s of the plan's departure.
    stop_t = red_stop_plan.t[np.argmax(red_stop_plan.v == 0.0)]
    plan_go = red_stop_plan.t[(red_stop_plan.t > stop_t) & (red_stop_plan.v > 0.5)][0]
    moving_again = log.t[(log.t > log.t0 + stop_t) & (log.v > 0.5)]
    assert moving_again.size and moving_again[0] - (log.t0 + plan_go) < 1.0, \
        (moving_again[:1], log.t0 + plan_go)


def test_stale_plan_brings_the_vehicle_to_a_stop(eco_plan):
    source = ReissuedPlan(lambda _state: eco_plan)
    cut = 12.0  # the planner dies 12 s after t0

    def dying_planner(now, state, t0):
        if t0 is not None and now > t0 + cut:
            return source.plan  # the last plan, never refreshed again
        return source(now, state, t0)

    controller = make_controller(VALUES)
    vehicle = LongitudinalVehicle(PARAMS)
    log = run_closed_loop(controller, vehicle, dying_planner, RUN_UP_S + cut + 8.0)
    t_cut = log.t0 + cut
    emergency = [t for t, m in zip(log.t, log.modes, strict=True) if m is Mode.EMERGENCY_STOP]
    assert emergency and emergency[0] - t_cut == pytest.approx(VALUES['plan_timeout_s'], abs=0.1)
    assert log.v[-1] == 0.0
    v_cut = np.interp(t_cut, log.t, log.v)
    travelled = log.s[-1] - np.interp(t_cut, log.t, log.s)
    # timeout + actuator delay at speed, then the emergency decel (plus the rate limit ramp)
    budget = v_cut * (VALUES['plan_timeout_s'] + 0.5) + v_cut ** 2 / (2 * VALUES['emergency_decel'])
    assert travelled <= budget, (travelled, budget)
    assert all('plan stale' in e for e, m in zip(log.errors, log.modes, strict=True)
               if m is Mode.EMERGENCY_STOP)


def test_lost_vehicle_state_brings_the_vehicle_to_a_stop(eco_plan):
    cut = 12.0

    def losing_feedback(now, state):
        return None if now > 2.0 + cut else state  # no new measurements after that

    log = drive(eco_plan, state_filter=losing_feedback)
    lost_at = 2.0 + cut
    modes_after = [m for t, m in zip(log.t, log.modes, strict=True)
                   if t > lost_at + VALUES['state_timeout_s'] + 0.05]
    assert modes_after and all(m is Mode.EMERGENCY_STOP for m in modes_after)
    assert log.v[-1] == 0.0
    assert np.all(log.throttle[log.t > lost_at + VALUES['state_timeout_s'] + 0.5] == 0.0)
