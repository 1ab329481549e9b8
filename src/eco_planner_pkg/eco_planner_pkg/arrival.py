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
"""
from __future__ import annotations

import math
from dataclasses import dataclass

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


def jerk_magnitude(limits: PlannerLimits) -> float:
    return min(limits.j_max, -limits.j_min)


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
        a0 = max(a0, -math.sqrt(2 * jerk_magnitude(limits) * v0))
    return v0, a0


def earliest_profile(ego: EgoState, limits: PlannerLimits, now: float) -> Profile:
    """Jerk-limited, time-optimal change to v_exp from the ego state, then cruise."""
    v0, a0 = physical_start(ego.v, ego.a, limits)
    segs = speed_change(v0, a0, limits.v_exp, limits.a_max, -limits.a_min,
                        jerk_magnitude(limits))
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
                 window_margin: float = 0.0, with_critical_time: bool = True) -> ArrivalPlan:
    """The arrival decision. The case does not need t_c (a direct feasibility check of the
    cubic at t_p decides); with_critical_time=False skips computing it for the report.
    """
    earliest = earliest_profile(ego, limits, now)
    if ego.s >= limits.stop_line + PASS_MARGIN:
        return ArrivalPlan(PASSED, now, ego.v, now, ego.v, None, None, None, earliest)
    t_e = earliest.time_at_position(limits.stop_line)
    if t_e is None:  # cannot happen with v_exp > 0, kept for safety
        t_e = now + 1e6
    v_e = earliest.state_at(t_e).v
    # one extra step of margin: a plan on the dt grid may reach the line up to dt after t_p
    window = signal.first_window(t_e, window_margin + limits.dt) if signal.valid else None
    if window is None:
        return ArrivalPlan(HOLD, t_e, v_e, None, 0.0, None, None, None, earliest)
    t_p = max(t_e, window.start)
    if window.must_stop:
        return ArrivalPlan(STOP_THEN_PROCEED, t_e, v_e, t_p, 0.0, None, window,
                           t_p + window.dwell, earliest)
    v_p = v_e
    if t_e >= window.start:  # green already at the earliest arrival: go as early as possible
        return ArrivalPlan(CRUISE, t_e, v_e, t_e, v_e, None, window, None, earliest)
    t_c = critical_time(ego, v_p, t_e, limits, now) if with_critical_time else None
    direct = Cubic.between(now, t_p - now, ego.s, ego.v, limits.stop_line, v_p)
    if direct.feasible(limits):
        return ArrivalPlan(CUBIC, t_e, v_e, t_p, v_p, t_c, window, None, earliest)
    return ArrivalPlan(STOP, t_e, v_e, t_p, v_p, t_c, window, t_p, earliest)
