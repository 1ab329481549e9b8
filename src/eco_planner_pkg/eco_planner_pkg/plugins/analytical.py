"""Analytical planner: the three cubic cases of METHOD.md, in closed form, no iteration.

- cruise (t_e = t_p): the earliest-arrival profile, a jerk-limited change to v_exp;
- cubic (t_e < t_p <= t_c): one cubic from (s, v) to (stop line, v_p) at t_p;
- stop (t_p > t_c): a cubic to a stop at the line, wait until t_p, a cubic restart.

Beyond the stop line the plan returns to v_exp with a jerk-limited speed change. Every
cubic is checked against the v, a and j bounds, and the cubic to the line also against
its continuation (it arrives slower where the change to v_exp would pass v_max:
cubic.line_cubic); an infeasible case falls back to the bounded stop profile
(jerk-limited stop at the line) and is flagged.

With a vehicle ahead (API 3) the arrival is no earlier than the shared earliest arrival
behind it (arrival.earliest_behind_lead). A plan that would still come closer than the
car-following rule before it reaches the line (`_keep_behind`) is capped: a later cubic
arrival in the same window if one keeps the rule, else a stop behind the lead. Beyond the
line the plan is not capped (the next plans and the tracker's gap layer keep it behind).
"""
from __future__ import annotations

import numpy as np
from eco_common.crossing import crossing_time, reached
from eco_common.lead import FOLLOW_MIN_GAP_M, FOLLOW_TIME_GAP_S, LeadPrediction
from eco_common.params import ParamSpec
from eco_common.trajectory import EgoState, Trajectory

from eco_planner_pkg import arrival as arr
from eco_planner_pkg.composite import (
    Wait,
    bounded_stop,
    compose,
    cruise_from,
    flag_if_out_of_bounds,
)
from eco_planner_pkg.cubic import line_cubic, restart_cubic, stop_cubic
from eco_planner_pkg.plugin_api import (
    META_CASE,
    META_FALLBACK,
    META_STATUS,
    META_T_ARRIVAL,
    META_V_ARRIVAL,
    PlannerLimits,
    PlannerPlugin,
    SignalView,
)
from eco_planner_pkg.profiles import (
    MIN_DECEL,
    Kinematic,
    Profile,
    decel_for_distance,
    speed_change,
    stop_segments,
)

NAME = 'analytical'
# A plan may come this close to the following rule's bound (m; the plan contract's
# tolerance on the lead, eco_planner_pkg.contract.LEAD_TOLERANCE).
LEAD_TOLERANCE = 0.05
# Where even full braking cannot keep the rule (a cut-in), a plan must do no worse than
# full braking plus this (the optimization planner's ocp.LEAD_SLACK_M).
LEAD_SLACK = 0.05
# Later arrivals tried for a go plan that comes too close: t_p plus these (s).
LATER_ARRIVALS = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
STOP_BEHIND_TRIES = 4


def _meta(case, t_arrival, v_arrival, fallback, status, plan: arr.ArrivalPlan | None, **extra):
    meta = {META_CASE: case, META_T_ARRIVAL: t_arrival, META_V_ARRIVAL: v_arrival,
            META_FALLBACK: fallback, META_STATUS: status}
    if plan is not None:
        meta.update(t_e=plan.t_e, t_p=plan.t_p, t_c=plan.t_c, v_p=plan.v_p)
    meta.update(extra)
    return meta


def bounded_stop_plan(ego: EgoState, now: float, limits: PlannerLimits, horizon: float,
                      planner: str, t_depart: float | None, reason: str,
                      plan: arr.ArrivalPlan | None = None) -> Trajectory:
    """Jerk-limited stop at the stop line (max braking if even that is too late), flagged.

    With t_depart the plan restarts to v_exp once stopped and t_depart has come.
    """
    stop = bounded_stop(ego, now, limits, t_depart)
    status = f'fallback:{reason}' + ('' if stop.before_line else ':cannot_stop_before_line')
    meta = _meta(arr.STOP, stop.t_depart, 0.0, True, status, plan)
    return compose(now, stop.pieces, limits, horizon, planner, **meta)


def _stop_and_restart(ego: EgoState, now: float, limits: PlannerLimits, horizon: float,
                      planner: str, plan: arr.ArrivalPlan, case: str,
                      t_depart: float | None) -> Trajectory:
    stop = stop_cubic(now, ego.s, max(ego.v, 0.0), limits.stop_line, limits)
    if stop is None:
        return bounded_stop_plan(ego, now, limits, horizon, planner, t_depart,
                                 'stop_cubic_infeasible', plan)
    t_stop = now + stop.T
    pieces = [stop, Wait(t_stop, limits.stop_line)]
    t_arrival = None
    if t_depart is not None:
        go_at = max(t_depart, t_stop)
        if case == arr.STOP_THEN_PROCEED:
            go_at = max(go_at, t_stop + plan.window.dwell)
        if plan.window is not None and go_at + limits.dt >= plan.window.end:
            # stopped too late for this window: hold at the line (the next plan finds the next)
            meta = _meta(arr.HOLD, None, None, False, 'ok', plan, t_stop=t_stop)
            return compose(now, pieces, limits, horizon, planner, **meta)
        restart = restart_cubic(go_at, limits.stop_line, limits)
        pieces += [restart, cruise_from(go_at + restart.T,
                                        Kinematic(limits.stop_line + 2 * limits.v_exp * restart.T / 3,
                                                  limits.v_exp, 0.0), limits)]
        t_arrival = go_at
    meta = _meta(case, t_arrival, 0.0, False, 'ok', plan, t_stop=t_stop)
    return compose(now, pieces, limits, horizon, planner, **meta)


def analytical_plan(ego: EgoState, signal: SignalView, now: float, limits: PlannerLimits,
                    horizon: float = 60.0, planner: str = NAME,
                    window_margin: float = 0.0,
                    lead: LeadPrediction | None = None) -> Trajectory:
    """The analytical controller as a pure function (the optimization plugin's fallback).

    Jerk is checked per cubic, not across the junctions where a new cubic starts.
    """
    plan = arr.plan_arrival(ego, signal, limits, now, window_margin, lead=lead)
    traj = _analytical_plan(ego, now, limits, horizon, planner, plan)
    if plan.lead is not None:
        if plan.case != arr.PASSED:
            traj = _keep_behind(traj, plan, ego, now, limits, horizon, planner, window_margin)
        traj = _clear_after_line(traj, plan, ego, now, limits, horizon, planner)
    return flag_if_out_of_bounds(traj, limits, check_jerk=False)


def _analytical_plan(ego: EgoState, now: float, limits: PlannerLimits,
                     horizon: float, planner: str, plan: arr.ArrivalPlan) -> Trajectory:
    start = Kinematic(ego.s, max(ego.v, 0.0), ego.a)
    if plan.case == arr.PASSED:
        meta = _meta(arr.PASSED, None, None, False, 'ok', plan)
        return compose(now, [_cruise_to(now, start, limits, _speed_after(plan, limits, now))],
                       limits, horizon, planner, **meta)
    if plan.case == arr.CRUISE:
        meta = _meta(arr.CRUISE, plan.t_e, plan.v_e, False, 'ok', plan)
        pieces = [plan.earliest]
        v_after = _speed_after(plan, limits, plan.t_e)
        if v_after < limits.v_exp:
            pieces.append(_cruise_to(plan.t_e, plan.earliest.state_at(plan.t_e), limits,
                                     v_after))
        return compose(now, pieces, limits, horizon, planner, **meta)
    if plan.case == arr.CUBIC:
        cubic = _cubic_plan(ego, now, limits, horizon, planner, plan, plan.t_p, plan.v_p)
        if cubic is not None:
            return cubic
        # the cubic arrives in bounds but no continuation from it stays within v_max, even
        # at a lower arrival speed: stop at the line and leave at t_p, as a late window does
        return _stop_and_restart(ego, now, limits, horizon, planner, plan, arr.STOP, plan.t_p)
    if plan.case == arr.HOLD:
        return _stop_and_restart(ego, now, limits, horizon, planner, plan, arr.HOLD, None)
    return _stop_and_restart(ego, now, limits, horizon, planner, plan, plan.case,
                             plan.t_depart)


def _cubic_plan(ego: EgoState, now: float, limits: PlannerLimits, horizon: float,
                planner: str, plan: arr.ArrivalPlan, t_p: float, v_p: float,
                **extra) -> Trajectory | None:
    """The cubic to the line at t_p (at v_p, or slower where the continuation beyond the
    line would exceed v_max: cubic.line_cubic), then the change to the speed after the
    line; None when no such cubic is within the bounds."""
    cubic = line_cubic(now, t_p - now, ego.s, ego.v, limits.stop_line, v_p, limits)
    if cubic is None:
        return None
    v_arrival = float(cubic.evaluate([t_p])[1][0])
    after = _cruise_to(t_p, Kinematic(limits.stop_line, v_arrival, cubic.accel_at(cubic.T)),
                       limits, _speed_after(plan, limits, t_p))
    meta = _meta(arr.CUBIC, t_p, v_arrival, False, 'ok', plan,
                 a_jump=cubic.accel_at(0.0) - ego.a, **extra)
    return compose(now, [cubic, after], limits, horizon, planner, **meta)


def _speed_after(plan: arr.ArrivalPlan, limits: PlannerLimits, when: float) -> float:
    """The speed a plan returns to beyond the stop line: v_exp, or behind a lead the lead's
    (expected) speed when the plan crosses, if that is lower."""
    if plan.lead is None:
        return limits.v_exp
    return min(limits.v_exp, float(plan.lead.states([when])[1][0]))


def _cruise_to(t0: float, state: Kinematic, limits: PlannerLimits, v_target: float) -> Profile:
    """Jerk-limited change to v_target from `state`, then cruise (cruise_from's profile)."""
    if v_target >= limits.v_exp:
        return cruise_from(t0, state, limits)
    v0, a0 = arr.physical_start(state.v, state.a, limits)
    return Profile(t0, Kinematic(state.s, v0, a0),
                   speed_change(v0, a0, max(v_target, 0.0), limits.a_max, -limits.a_min,
                                limits.jerk))


def _clear_after_line(traj: Trajectory, plan: arr.ArrivalPlan, ego: EgoState, now: float,
                      limits: PlannerLimits, horizon: float, planner: str) -> Trajectory:
    """Beyond the stop line, within the lead's own prediction (what the plan contract
    judges): a plan that comes within d0 of the lead's predicted rear there (a lead that
    stops, or stands, beyond the line) stops d0 behind it instead."""
    pred = plan.lead.prediction
    check = (traj.s > limits.stop_line) & (traj.t <= pred.end_time)
    if not check.any():
        return traj
    t = traj.t[check]
    close = np.flatnonzero(traj.s[check] > pred.positions(t) - FOLLOW_MIN_GAP_M + LEAD_TOLERANCE)
    if not len(close):
        return traj
    x = float(pred.positions([t[close[0]]])[0]) - FOLLOW_MIN_GAP_M
    pieces = _stop_at(ego, now, limits, x)
    capped = compose(now, pieces, limits, horizon, planner)
    t_arrival = v_arrival = None
    if not reached(ego.s, limits.stop_line):
        t_arrival = crossing_time(capped.t, capped.s, limits.stop_line, capped.v)
        if t_arrival is not None:
            v_arrival = float(np.interp(t_arrival, capped.t, capped.v))
    meta = dict(traj.meta)
    meta.update(_meta(arr.STOP, t_arrival, v_arrival, False, 'ok', plan, t_stop=pieces[1].t0,
                      lead_cap='stop_behind_past_line'))
    return Trajectory(capped.t, capped.s, capped.v, capped.a, capped.stamp, planner, meta)


def _rule_bound(ego: EgoState, now: float, limits: PlannerLimits, ahead: arr.ExpectedLead):
    """u(t) = max(s_lead(t) - d0, full braking's s + h v + LEAD_SLACK): the following rule,
    relaxed where even full braking from the start cannot keep it (as ocp.lead_bounds)."""
    v0, a0 = arr.physical_start(ego.v, ego.a, limits)
    full = Profile(now, Kinematic(ego.s, v0, a0),
                   stop_segments(v0, a0, -limits.a_min, limits.jerk))

    def bound(times):
        s_b, v_b, _ = full.evaluate(times)
        return np.maximum(ahead.positions(times) - FOLLOW_MIN_GAP_M,
                          s_b + FOLLOW_TIME_GAP_S * np.maximum(v_b, 0.0) + LEAD_SLACK)
    return bound


def _excess(traj: Trajectory, bound, limits: PlannerLimits) -> tuple[float, float | None]:
    """Largest s + h v - u(t) over the plan's samples before the stop line, and the first
    time it is above LEAD_TOLERANCE (None: the plan keeps the rule)."""
    before = traj.s <= limits.stop_line
    if not before.any():
        return 0.0, None
    t = traj.t[before]
    over = traj.s[before] + FOLLOW_TIME_GAP_S * traj.v[before] - bound(t)
    bad = np.flatnonzero(over > LEAD_TOLERANCE)
    return float(over.max()), (float(t[bad[0]]) if len(bad) else None)


def _stop_at(ego: EgoState, now: float, limits: PlannerLimits, x: float) -> list:
    """The gentlest jerk-limited stop at x (short of it when even MIN_DECEL stops short),
    full braking when x cannot be reached at rest; then standing."""
    v0, a0 = arr.physical_start(ego.v, ego.a, limits)
    jerk = limits.jerk
    d = x - ego.s
    decel = decel_for_distance(v0, a0, d, MIN_DECEL, -limits.a_min, jerk) if d > 0 else None
    stop = Profile(now, Kinematic(ego.s, v0, a0),
                   stop_segments(v0, a0, -limits.a_min if decel is None else decel, jerk))
    return [stop, Wait(stop.end_time, stop.end_state.s)]


def _keep_behind(traj: Trajectory, plan: arr.ArrivalPlan, ego: EgoState, now: float,
                 limits: PlannerLimits, horizon: float, planner: str,
                 window_margin: float) -> Trajectory:
    """Cap a plan that comes closer than the following rule to the expected lead before it
    reaches the stop line.

    First a later arrival in the same window (t_p + LATER_ARRIVALS, the cubic to the line
    at the speed the rule allows then) if one is feasible and keeps the rule; otherwise a
    stop behind the lead: at min(stop line, s_lead(t1) - d0) with t1 the plan's first
    time too close, moved back by the remaining excess up to STOP_BEHIND_TRIES times, and
    full braking when even that comes too close (which, by the relaxation, it never does).
    The stop holds there: the next plans restart when the lead has moved on.
    """
    ahead = plan.lead
    bound = _rule_bound(ego, now, limits, ahead)
    worst, first = _excess(traj, bound, limits)
    if first is None:
        return traj
    window = plan.window
    if plan.case in (arr.CUBIC, arr.CRUISE) and window is not None:
        for later in LATER_ARRIVALS:
            t_p = plan.t_p + later
            if t_p + window_margin + limits.dt >= window.end or t_p - now > horizon:
                break
            v_p = min(plan.v_e, max(arr.allowed_crossing_speed(ahead, limits, t_p),
                                    arr.CROSS_SPEED_MIN))
            candidate = _cubic_plan(ego, now, limits, horizon, planner, plan, t_p, v_p,
                                    lead_cap='later_arrival')
            if candidate is not None and _excess(candidate, bound, limits)[1] is None:
                return candidate
    x = min(limits.stop_line, float(ahead.positions([first])[0]) - FOLLOW_MIN_GAP_M)
    for _ in range(STOP_BEHIND_TRIES):
        pieces = _stop_at(ego, now, limits, x)
        over, first = _excess(compose(now, pieces, limits, horizon, planner), bound, limits)
        if first is None:
            break
        x -= max(over, LEAD_TOLERANCE)
    else:
        pieces = _stop_at(ego, now, limits, ego.s)   # full braking
    meta = _meta(arr.STOP, None, None, False, 'ok', plan, t_stop=pieces[1].t0,
                 lead_cap='stop_behind', lead_excess=worst)
    return compose(now, pieces, limits, horizon, planner, **meta)


class AnalyticalPlanner(PlannerPlugin):
    api_version = 3   # plan() takes the lead
    name = NAME
    parameters = (  # read-only: configure() reads them once
        ParamSpec('horizon', 60.0, 'plan length (s); the plan also ends past exit_s', 5.0, 600.0,
                  read_only=True),
        ParamSpec('window_margin', 0.0, 'an arrival must leave this much green before the '
                  'window ends (s)', 0.0, 30.0, read_only=True),
    )

    def configure(self, params):
        self._apply_params(params)

    def reset(self):
        pass

    def plan(self, ego, signal, now, lead=None):
        return analytical_plan(ego, signal, now, self.limits, float(self.params['horizon']),
                               self.name, float(self.params['window_margin']), lead)
