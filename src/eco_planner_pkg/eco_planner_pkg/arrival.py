"""Shared arrival logic: earliest arrival t_e, the crossing window, t_p, t_c and the case.

Every plugin calls `plan_arrival` so that they agree on when the stop line may be crossed.

- t_e: earliest arrival at the stop line, accelerating towards v_exp under the a, j and v
  limits (jerk-limited, time-optimal speed change, then cruise). v_e is the speed there.
- t_p: the predicted arrival, max(t_e, start) of the first window that is still open at
  that time (likely_end timing, or the conservative timing of the SignalView).
- t_c: the critical time, the latest arrival for which one cubic from the current state
  to (stop line, v_p) stays within the bounds (it would need negative speed beyond it).
- case: cruise (t_p = t_e), cubic (t_e < t_p <= t_c), stop (t_p > t_c: stop, wait,
  restart), stop_then_proceed (flashing red / dark), hold (no usable SPaT or no window:
  stop at the line and wait), passed (already beyond the stop line).

The vehicle ahead (API 3): `earliest_behind_lead` is the earliest arrival at the line that
the car-following rule s_ego(t) <= s_lead(t) - (d0 + h v(t)) allows (eco_common.lead's
FOLLOW_MIN_GAP_M and FOLLOW_TIME_GAP_S), from the lead as `expected_lead` continues its
prediction (a queue standing at the line discharges after the green). `plan_arrival`
takes the first window, and the arrival, no earlier than max(t_e, that time). The
analytical and the optimization planner both call it, so they agree on the arrival with a
lead as they do without.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from eco_common.lead import (
    DEFAULT_LENGTH_M,
    FOLLOW_MIN_GAP_M,
    FOLLOW_TIME_GAP_S,
    LeadPrediction,
)
from eco_common.trajectory import EgoState

from eco_planner_pkg.cubic import Cubic
from eco_planner_pkg.plugin_api import CrossingWindow, PlannerLimits, SignalView
from eco_planner_pkg.profiles import Kinematic, Profile, speed_change

CRUISE = 'cruise'
CUBIC = 'cubic'
STOP = 'stop'
STOP_THEN_PROCEED = 'stop_then_proceed'
HOLD = 'hold'
PASSED = 'passed'

_T_C_SEARCH = 180.0  # s beyond t_e searched for the critical time
# a vehicle within this distance past the stop line has not crossed yet: solver round-off
# of a stop exactly at the line must not turn into "passed" and a start on red
PASS_MARGIN = 0.05

# --- the vehicle ahead (see `expected_lead` and `earliest_behind_lead`)
# A prediction that ends slower than this ends standing (a queue, a stop at the red).
QUEUE_STANDING_SPEED = 0.5      # m/s
# Start-up lost time per queue position. A queue's start wave travels back at about
# 5.5 m/s (measured start waves are 15 to 25 km/h) over a jam spacing of QUEUE_SPACING_M,
# so each position starts ~1.2 s after the one ahead; the first reacts 1.2 s after the
# green (the HCM's ~2 s start-up lost time is shared by the first two or three cars).
QUEUE_START_DELAY_S = 1.2
# Jam spacing used to count positions: a vehicle of the default length plus the standing
# gap d0 of the following rule (the bench's own cars queue so).
QUEUE_SPACING_M = DEFAULT_LENGTH_M + FOLLOW_MIN_GAP_M
# A discharging queue accelerates at this to v_exp (a passenger car leaving a queue:
# 1.5 to 2.5 m/s²; the middle: at the low end the ego planned to cross seconds after the
# queue had gone, see expected_lead).
QUEUE_DISCHARGE_ACCEL = 2.0     # m/s²
# The ego crosses no slower than this behind a lead: the lead must leave at least
# d0 + h·CROSS_SPEED_MIN past the line (a lead standing just past it blocks the line).
CROSS_SPEED_MIN = 1.0           # m/s (eco_common.lead.TIME_GAP_MIN_SPEED)
LEAD_SEARCH_S = 180.0           # s from now searched for the lead's clearing of the line
LOST_SUFFIX = ':lost'           # LeadPrediction.braking's source: a phantom, never discharges


@dataclass(frozen=True)
class ArrivalPlan:
    case: str
    t_e: float
    v_e: float
    t_p: float | None     # planned arrival at the stop line (None: hold, no window)
    v_p: float            # planned speed at the stop line
    t_c: float | None
    window: CrossingWindow | None
    t_depart: float | None  # earliest time to leave the line after a stop (stop cases)
    earliest: Profile
    # the vehicle ahead: the earliest arrival it allows (None: no lead) and how it is
    # expected to move (the planners' following constraint uses the same)
    t_lead: float | None = None
    lead: ExpectedLead | None = None


@dataclass(frozen=True)
class ExpectedLead:
    """The lead as the planners expect it to move: its prediction, then a continuation.

    The prediction (interpolated), then its last speed held (LeadPrediction.positions' own
    rule), except for a queue (`discharge_at` set), which stands until discharge_at, inside
    the prediction or beyond it, and then accelerates at QUEUE_DISCHARGE_ACCEL to `v_free`.
    """
    prediction: LeadPrediction
    discharge_at: float | None = None
    v_free: float = 10.0
    queue_position: int = 0

    def states(self, times) -> tuple[np.ndarray, np.ndarray]:
        """The lead's rear s and its speed v at `times` (absolute)."""
        p = self.prediction
        times = np.asarray(times, dtype=float)
        s = np.interp(times, p.t, p.s)
        v = np.interp(times, p.t, p.v)
        t_cut = p.t[-1] if self.discharge_at is None else min(p.t[-1], self.discharge_at)
        beyond = times > t_cut
        if beyond.any():
            t_end, s_end = float(t_cut), float(np.interp(t_cut, p.t, p.s))
            if self.discharge_at is None:
                v_end = max(float(p.v[-1]), 0.0)
                s[beyond] = s_end + v_end * (times[beyond] - t_end)
                v[beyond] = v_end
            else:
                go = np.maximum(times[beyond] - max(self.discharge_at, t_end), 0.0)
                ramp = np.minimum(go, self.v_free / QUEUE_DISCHARGE_ACCEL)
                s[beyond] = (s_end + 0.5 * QUEUE_DISCHARGE_ACCEL * ramp * ramp
                             + self.v_free * (go - ramp))
                v[beyond] = QUEUE_DISCHARGE_ACCEL * ramp
        return s, np.maximum(v, 0.0)

    def positions(self, times) -> np.ndarray:
        return self.states(times)[0]


def expected_lead(lead: LeadPrediction, signal: SignalView, limits: PlannerLimits) -> ExpectedLead:
    """The lead's continuation beyond its prediction, for planning.

    A prediction that ends standing (slower than QUEUE_STANDING_SPEED) with the lead's front
    before the stop line is a queue at this signal: it is taken to start moving at
    max(the prediction's stamp, start of the first window open then + QUEUE_START_DELAY_S
    x its queue position), position 1 being the first car at the line and each QUEUE_SPACING_M
    further back one more (a must-stop window, flashing red or dark, adds its dwell per
    position: every car stops at the line first). Every other prediction continues at its
    last speed, as LeadPrediction.positions does: a lead standing past the line, a lost
    lead's phantom (source ending ':lost', assumed stopped for good) and any queue when
    the SPaT gives no window (then it stands, and the ego with it).

    The queue model overrides the prediction inside its horizon: a constant-acceleration
    prediction of a standing car says it stands for all of it, which the SPaT can know
    better. Measured on sumo-queue (600 veh/h, seeds 1-5, optimization): when the estimate respected the standing prediction (discharge no earlier than its end), the planner glided 24-48 m behind the queue and crossed 8-11 s after the green, 3 s after the stop-and-go driver, and its plans promised less than J^B (G undefined in 5 of 5); with the queue model inside the prediction and 2.0 m/s² it crosses with J^B (T_pass 42.8-46.8 s against 42.4-47.5 s) and G is defined in 3 of 5. The plan contract judges the first 3 s against the raw
    prediction (contract.LEAD_HORIZON_S), and the tracker the lead as reported.
    """
    p = lead
    t_end, s_end, v_end = float(p.t[-1]), float(p.s[-1]), float(p.v[-1])
    front = s_end + float(p.length)
    queued = (v_end < QUEUE_STANDING_SPEED and front <= limits.stop_line + PASS_MARGIN
              and not p.source.endswith(LOST_SUFFIX) and signal.valid)
    if not queued:
        return ExpectedLead(p, None, limits.v_exp)
    window = signal.first_window(t_end)
    if window is None:
        return ExpectedLead(p, None, limits.v_exp)
    position = 1 + int(max(limits.stop_line - front, 0.0) // QUEUE_SPACING_M)
    per_position = QUEUE_START_DELAY_S + (window.dwell if window.must_stop else 0.0)
    start = max(p.stamp, window.start + per_position * position)
    return ExpectedLead(p, start, limits.v_exp, position)


def earliest_behind_lead(lead: ExpectedLead, limits: PlannerLimits, now: float,
                         v_cross: float) -> tuple[float, float]:
    """The earliest arrival at the stop line that the following rule allows behind `lead`.

    At an arrival t the ego's front is at the line, so the rule
    s_ego(t) <= s_lead(t) - (d0 + h v(t)) needs the lead's rear d0 + h v past the line,
    with v the crossing speed. Behind a lead the ego crosses at most at the lead's speed
    (following it) and at most at v_cross (its own arrival speed, v_e), and never slower
    than CROSS_SPEED_MIN. Returns (t, v_allowed): the first time on the grid now + k dt
    at which the lead's rear is d0 + h·max(min(v_cross, v_lead), CROSS_SPEED_MIN) past the
    line, and the crossing speed the rule allows then; (inf, 0) if the lead does not get
    there within LEAD_SEARCH_S (e.g. a phantom standing ahead, a lead stopped on the line).

    Only the lead is judged, not whether the ego can get behind it in time: the caller
    takes max(t_e, this).
    """
    times = now + limits.dt * np.arange(int(round(LEAD_SEARCH_S / limits.dt)) + 1)
    s, v = lead.states(times)
    need = np.maximum(np.minimum(v, v_cross), CROSS_SPEED_MIN)
    ok = s >= limits.stop_line + FOLLOW_MIN_GAP_M + FOLLOW_TIME_GAP_S * need
    if not ok.any():
        return math.inf, 0.0
    k = int(np.argmax(ok))
    return float(times[k]), allowed_crossing_speed(lead, limits, float(times[k]))


def allowed_crossing_speed(lead: ExpectedLead, limits: PlannerLimits, when: float) -> float:
    """The highest speed at the line at `when` that keeps the following rule."""
    s = float(lead.positions([when])[0])
    return max((s - limits.stop_line - FOLLOW_MIN_GAP_M) / FOLLOW_TIME_GAP_S, 0.0)


def physical_start(v: float, a: float, limits: PlannerLimits) -> tuple[float, float]:
    """Speed and acceleration clamped to what the limits can continue from.

    A deceleration stronger than -sqrt(2 j v) cannot be released (at |j| <= j_max) before
    the speed reaches zero: the vehicle stops and the brake holds it, which no
    jerk-limited profile with v >= 0 can represent. Such a measured deceleration is capped
    to -sqrt(2 j v), the strongest one from which a jerk-limited release ends exactly at
    rest (at rest: a >= 0).
    """
    v0 = min(max(v, 0.0), limits.v_max)
    a0 = min(max(a, limits.a_min), limits.a_max)
    if a0 < 0:
        a0 = max(a0, -math.sqrt(2 * limits.jerk * v0))
    return v0, a0


def earliest_profile(ego: EgoState, limits: PlannerLimits, now: float) -> Profile:
    """Jerk-limited, time-optimal change to v_exp from the ego state, then cruise."""
    v0, a0 = physical_start(ego.v, ego.a, limits)
    segs = speed_change(v0, a0, limits.v_exp, limits.a_max, -limits.a_min,
                        limits.jerk)
    return Profile(now, Kinematic(ego.s, v0, a0), segs)


def critical_time(ego: EgoState, v_p: float, t_e: float, limits: PlannerLimits,
                  now: float) -> float | None:
    """Latest arrival time for which a single cubic to (stop line, v_p) is feasible."""
    def ok(t_arr: float) -> bool:
        T = t_arr - now
        if T <= 1e-3:
            return False
        return Cubic.between(now, T, ego.s, ego.v, limits.stop_line, v_p).feasible(limits)

    step = 5.0  # coarse scan, then bisection: t_c is needed to ~1 ms, not better
    last_ok = None
    t = max(t_e, now + 1e-2)
    while t <= t_e + _T_C_SEARCH:
        if ok(t):
            last_ok = t
        elif last_ok is not None:
            break
        t += step
    if last_ok is None:
        return None
    lo, hi = last_ok, last_ok + step
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def plan_arrival(ego: EgoState, signal: SignalView, limits: PlannerLimits, now: float,
                 window_margin: float = 0.0, with_critical_time: bool = True,
                 lead: LeadPrediction | None = None) -> ArrivalPlan:
    """The arrival decision. The case does not need t_c (a direct feasibility check of the
    cubic at t_p decides); with_critical_time=False skips computing it for the report.

    With a `lead` the arrival is no earlier than earliest_behind_lead (t_lead): the window
    is the first one open at max(t_e, t_lead), t_p = max(t_e, t_lead, window start), and
    v_p is capped to the crossing speed the rule allows at t_p. Cruise needs t_lead <= t_e.
    """
    earliest = earliest_profile(ego, limits, now)
    ahead = None if lead is None else expected_lead(lead, signal, limits)
    if ego.s >= limits.stop_line + PASS_MARGIN:
        return ArrivalPlan(PASSED, now, ego.v, now, ego.v, None, None, None, earliest,
                           lead=ahead)
    t_e = earliest.time_at_position(limits.stop_line)
    if t_e is None:  # cannot happen with v_exp > 0, kept for safety
        t_e = now + 1e6
    v_e = earliest.state_at(t_e).v
    t_lead = None
    t_min = t_e
    if ahead is not None:
        t_lead, _ = earliest_behind_lead(ahead, limits, now, v_e)
        t_min = max(t_e, t_lead)
    extra = dict(t_lead=t_lead, lead=ahead)
    # one extra step of margin: a plan on the dt grid may reach the line up to dt after t_p
    window = (signal.first_window(t_min, window_margin + limits.dt)
              if signal.valid and math.isfinite(t_min) else None)
    if window is None:
        return ArrivalPlan(HOLD, t_e, v_e, None, 0.0, None, None, None, earliest, **extra)
    t_p = max(t_min, window.start)
    if window.must_stop:
        return ArrivalPlan(STOP_THEN_PROCEED, t_e, v_e, t_p, 0.0, None, window,
                           t_p + window.dwell, earliest, **extra)
    v_p = v_e
    if ahead is not None:
        v_p = min(v_e, max(allowed_crossing_speed(ahead, limits, t_p), CROSS_SPEED_MIN))
    if t_e >= window.start and t_min == t_e:
        # green already at the earliest arrival (and no lead in the way): go at once
        return ArrivalPlan(CRUISE, t_e, v_e, t_e, v_e, None, window, None, earliest, **extra)
    t_c = critical_time(ego, v_p, t_e, limits, now) if with_critical_time else None
    direct = Cubic.between(now, t_p - now, ego.s, ego.v, limits.stop_line, v_p)
    if direct.feasible(limits):
        return ArrivalPlan(CUBIC, t_e, v_e, t_p, v_p, t_c, window, None, earliest, **extra)
    return ArrivalPlan(STOP, t_e, v_e, t_p, v_p, t_c, window, t_p, earliest, **extra)
