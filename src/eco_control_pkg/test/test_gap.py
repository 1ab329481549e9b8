"""The tracker's gap layer (eco_control_pkg.gap): a plan that ignores the vehicle ahead is
held off it by the tracker alone, on the real vehicle model, with every intervention
counted. A lead that lies, or goes silent, never reads as a free road."""
from __future__ import annotations

import math

import numpy as np
import pytest
from dbw_can_bridge.vehicle_model import Disturbances, LongitudinalVehicle, load_vehicle_params
from eco_common.lead import (
    FLOOR_MIN_GAP_M,
    LOST,
    LeadInput,
    LeadPrediction,
    predict,
)
from eco_common.trajectory import EgoState, Trajectory
from eco_control_pkg.closed_loop import run_closed_loop
from eco_control_pkg.parameters import load_tracker_yaml, make_controller

PARAMS = load_vehicle_params('default')
VALUES = load_tracker_yaml()


def cruise(v: float):
    """A plan source that ignores the lead: cruise at v from wherever the vehicle is."""
    def source(now, state, t0):
        t = now + np.arange(0.0, 20.0, 0.1)
        return Trajectory.from_arrays(t, state.s + v * (t - now), np.full(len(t), v),
                                      np.zeros(len(t)), now)
    return source


class ScriptedLead:
    """A lead at constant speed that brakes at `decel` to a stop from `brake_at`."""

    def __init__(self, s0, v0, brake_at, decel, period=0.1, silent_from=math.inf):
        self.s0, self.v0, self.brake_at, self.decel = s0, v0, brake_at, decel
        self.period, self.silent_from = period, silent_from
        self.inputs = LeadInput()
        self.next = 0.0
        self.truth: list[tuple[float, float]] = []

    def state(self, t):
        if t <= self.brake_at:
            return self.s0 + self.v0 * t, self.v0, 0.0
        tb = min(t - self.brake_at, self.v0 / self.decel)
        s = self.s0 + self.v0 * self.brake_at + self.v0 * tb - 0.5 * self.decel * tb * tb
        v = max(self.v0 - self.decel * (t - self.brake_at), 0.0)
        return s, v, -self.decel if v > 0 else 0.0

    def __call__(self, now, ego):
        s, v, a = self.state(now)
        self.truth.append((now, s - ego.s))
        if now >= self.next - 1e-9:
            self.next = now + self.period
            if now < self.silent_from:
                self.inputs.on_lead(predict(s, v, a, 4.6, now), now, ego.s)
        return self.inputs.assumed(now).lead


@pytest.mark.parametrize('v, gap, decel', [(10.0, 17.0, 4.0), (10.0, 12.0, 4.0),
                                           (8.0, 10.0, 4.0), (5.0, 8.0, 4.0),
                                           (10.0, 20.0, 6.0)])
def test_a_lead_blind_plan_never_reaches_a_lead_that_brakes_hard(v, gap, decel):
    controller = make_controller(VALUES)
    vehicle = LongitudinalVehicle(PARAMS, Disturbances(), s0=0.0, v0=v)
    lead = ScriptedLead(gap, v, brake_at=5.0, decel=decel)
    run_closed_loop(controller, vehicle, cruise(v), 20.0, lead_source=lead)
    gaps = np.array([g for _t, g in lead.truth])
    assert gaps.min() > 0.5, gaps.min()           # never an overlap, half a metre to spare
    counts = controller.envelope_counts
    assert counts['gap_steps'] + counts['gap_brake_steps'] > 0   # it acted, and said so
    assert gaps[-1] == pytest.approx(FLOOR_MIN_GAP_M, abs=1.5)   # stopped behind it


def test_a_lead_that_goes_silent_is_braked_for_at_its_limit_never_driven_through():
    controller = make_controller(VALUES)
    vehicle = LongitudinalVehicle(PARAMS, Disturbances(), s0=0.0, v0=10.0)
    # it drives on for real, but its reports stop: the tracker must assume it brakes
    lead = ScriptedLead(20.0, 10.0, brake_at=math.inf, decel=4.0, silent_from=3.0)
    log = run_closed_loop(controller, vehicle, cruise(10.0), 15.0, lead_source=lead)
    assert lead.inputs.assumed(15.0).status == LOST
    phantom_stop = 20.0 + 10.0 * 2.9 + 10.0 ** 2 / (2 * lead.inputs.lost_decel)
    assert log.s.max() < phantom_stop - 1.0      # it stopped behind where the lead would be
    assert log.v[-1] < 0.1


def test_without_a_lead_the_layer_changes_nothing():
    runs = []
    for lead_source in (None, lambda now, ego: None):
        controller = make_controller(VALUES)
        vehicle = LongitudinalVehicle(PARAMS, Disturbances(), s0=0.0, v0=8.0)
        runs.append(run_closed_loop(controller, vehicle, cruise(10.0), 8.0,
                                    lead_source=lead_source))
        assert controller.envelope_counts['gap_steps'] == 0
    assert np.array_equal(runs[0].a_cmd, runs[1].a_cmd)


def test_a_lead_far_ahead_at_the_same_speed_does_not_wake_the_layer():
    controller = make_controller(VALUES)
    vehicle = LongitudinalVehicle(PARAMS, Disturbances(), s0=0.0, v0=10.0)
    lead = ScriptedLead(40.0, 10.0, brake_at=math.inf, decel=4.0)
    run_closed_loop(controller, vehicle, cruise(10.0), 10.0, lead_source=lead)
    counts = controller.envelope_counts
    assert counts['gap_steps'] == 0 and counts['gap_brake_steps'] == 0


def test_the_tracker_core_rejects_a_nan_or_behind_lead_and_keeps_the_last_one():
    from eco_control_pkg.parameters import make_tracker_core
    core = make_tracker_core(dict(VALUES))
    core.on_state(EgoState(50.0, 10.0, 0.0, 100.0))
    good = predict(70.0, 10.0, 0.0, 4.6, 100.0)
    assert core.on_lead(good, 100.0) == ''
    bad = LeadPrediction(good.t, good.s.copy(), good.v, good.a, good.length)
    bad.s[0] = math.nan
    assert core.on_lead(bad, 100.1) == 'lead s is not finite'
    assert core.on_lead(predict(40.0, 10.0, 0.0, 4.6, 100.2), 100.2).startswith(
        'lead rear 40.00 m is behind the ego front 50.00 m')
    assumed = core.leads.assumed(100.3)
    assert assumed.lead is good
    assert core.leads.assumed(101.0).status == LOST    # and then it ages into braking
