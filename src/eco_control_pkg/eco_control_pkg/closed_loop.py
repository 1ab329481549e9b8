"""A ROS-free closed loop: plan source + LongitudinalController + vehicle model.

It runs the test lifecycle at the control rate: the vehicle starts at s0 (−10 m) at the
entry speed, the controller holds that speed until s reaches engage_s, then follows the
plans the plan source returns. Used by the tests and usable by a lockstep simulator.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from eco_common.lead import LeadPrediction
from eco_common.trajectory import EgoState, Trajectory

from eco_control_pkg.controller import ControlOutput, LongitudinalController, Mode
from eco_control_pkg.safety import RedPhase

# plan_source(now, state, engage_time) -> the newest plan, or None (none yet / lost).
# engage_time is None until the vehicle crossed engage_s (t0).
PlanSource = Callable[[float, EgoState, float | None], Trajectory | None]
RedSource = Callable[[float], RedPhase | None]
# lead_source(now, measured ego) -> the lead the tracker assumes (None: free road)
LeadSource = Callable[[float, EgoState], LeadPrediction | None]


class ReissuedPlan:
    """One plan, made at t0 by `make(t0, state)` and reissued every `period` with a fresh
    stamp, as a rolling-horizon planner does whose new plans equal the first one.
    `make` returns the plan in times relative to t0; it is shifted to absolute time."""

    def __init__(self, make: Callable[[EgoState], Trajectory], period: float = 0.1):
        self.make = make
        self.period = period
        self.plan: Trajectory | None = None
        self._issued_at = -math.inf

    def __call__(self, now: float, state: EgoState, t0: float | None) -> Trajectory | None:
        if t0 is None:
            return None
        if self.plan is None:
            rel = self.make(state)
            self.plan = Trajectory.from_arrays(rel.t + t0, rel.s, rel.v, rel.a, t0, rel.planner)
            self._issued_at = t0
        if now - self._issued_at >= self.period - 1e-9:
            self._issued_at = now
            self.plan = replace(self.plan, stamp=now)
        return self.plan


@dataclass
class ClosedLoopLog:
    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    s_ref: np.ndarray
    v_ref: np.ndarray
    throttle: np.ndarray
    brake: np.ndarray
    a_cmd: np.ndarray
    modes: list[Mode]
    errors: list[str]
    t0: float | None

    def tracking_mask(self) -> np.ndarray:
        """Samples from t0 on that have a reference (the evaluation window)."""
        if self.t0 is None:
            return np.zeros_like(self.t, dtype=bool)
        return (self.t >= self.t0) & np.isfinite(self.s_ref)

    def position_rmse(self) -> float:
        m = self.tracking_mask()
        return float(np.sqrt(np.mean((self.s[m] - self.s_ref[m]) ** 2)))

    def speed_rmse(self) -> float:
        m = self.tracking_mask()
        return float(np.sqrt(np.mean((self.v[m] - self.v_ref[m]) ** 2)))

    def max_abs_position_error(self, t_from: float | None = None,
                               t_to: float | None = None) -> float:
        m = self.tracking_mask()
        if t_from is not None:
            m &= self.t >= t_from
        if t_to is not None:
            m &= self.t < t_to
        return float(np.max(np.abs(self.s[m] - self.s_ref[m]))) if np.any(m) else 0.0


def run_closed_loop(controller: LongitudinalController, vehicle, plan_source: PlanSource,
                    duration: float, red_source: RedSource | None = None,
                    state_filter: Callable[[float, EgoState], EgoState | None] | None = None,
                    stop_when: Callable[[EgoState], bool] | None = None,
                    lead_source: LeadSource | None = None) -> ClosedLoopLog:
    """Simulate `duration` seconds at the controller's period.

    `vehicle` is a dbw_can_bridge LongitudinalVehicle (step(dt, throttle_pct, brake_decel)
    -> VehicleState(t, s, v, a), and its initial state in .state or from a zero step).
    `state_filter` may replace or drop (None) the measured state, to model lost feedback.
    """
    dt = controller.config.control_period_s
    n = int(round(duration / dt))
    rec = {k: np.full(n, np.nan) for k in
           ('t', 's', 'v', 'a', 's_ref', 'v_ref', 'throttle', 'brake', 'a_cmd')}
    modes: list[Mode] = []
    errors: list[str] = []
    vs = _initial_state(vehicle)
    t0: float | None = None
    pedals = (0.0, 0.0)
    last_state: EgoState | None = None
    count = 0
    for k in range(n):
        now = k * dt
        measured = EgoState(s=vs.s, v=vs.v, a=vs.a, stamp=now)
        if state_filter is not None:
            measured = state_filter(now, measured)
        if measured is not None:
            last_state = measured
        if t0 is None and vs.s >= controller.config.engage_s:
            t0 = now
        plan = plan_source(now, EgoState(vs.s, vs.v, vs.a, now), t0)
        red = red_source(now) if red_source is not None else None
        lead = lead_source(now, EgoState(vs.s, vs.v, vs.a, now)) if lead_source else None
        out: ControlOutput = controller.step(now, last_state, plan, red, lead)
        pedals = (out.throttle_pct, out.brake_decel)
        for key, value in (('t', now), ('s', vs.s), ('v', vs.v), ('a', vs.a),
                           ('s_ref', out.s_ref), ('v_ref', out.v_ref),
                           ('throttle', pedals[0]), ('brake', pedals[1]), ('a_cmd', out.a_cmd)):
            rec[key][k] = value
        modes.append(out.mode)
        errors.append(out.error)
        count = k + 1
        vs = vehicle.step(dt, *pedals)
        if stop_when is not None and stop_when(EgoState(vs.s, vs.v, vs.a, now + dt)):
            break
    trimmed = {k: v[:count] for k, v in rec.items()}
    return ClosedLoopLog(modes=modes, errors=errors, t0=t0, **trimmed)


def _initial_state(vehicle):
    state = getattr(vehicle, 'state', None)
    if state is not None:
        return state
    return vehicle.step(0.0, 0.0, 0.0)
