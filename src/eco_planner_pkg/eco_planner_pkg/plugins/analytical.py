"""Analytical planner: the three cubic cases of METHOD.md, in closed form, no iteration.

- cruise (t_e = t_p): the earliest-arrival profile, a jerk-limited change to v_exp;
- cubic (t_e < t_p <= t_c): one cubic from (s, v) to (stop line, v_p) at t_p;
- stop (t_p > t_c): a cubic to a stop at the line, wait until t_p, a cubic restart.

Beyond the stop line the plan returns to v_exp with a jerk-limited speed change. Every
cubic is checked against the v, a and j bounds; an infeasible case falls back to the
bounded stop profile (jerk-limited stop at the line) and is flagged.
"""
from __future__ import annotations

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
from eco_planner_pkg.cubic import Cubic, restart_cubic, stop_cubic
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
from eco_planner_pkg.profiles import Kinematic

NAME = 'analytical'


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
                    window_margin: float = 0.0) -> Trajectory:
    """The analytical controller as a pure function (the optimization plugin's fallback).

    Jerk is checked per cubic, not across the junctions where a new cubic starts.
    """
    return flag_if_out_of_bounds(
        _analytical_plan(ego, signal, now, limits, horizon, planner, window_margin), limits,
        check_jerk=False)


def _analytical_plan(ego: EgoState, signal: SignalView, now: float, limits: PlannerLimits,
                     horizon: float, planner: str, window_margin: float) -> Trajectory:
    plan = arr.plan_arrival(ego, signal, limits, now, window_margin)
    start = Kinematic(ego.s, max(ego.v, 0.0), ego.a)
    if plan.case == arr.PASSED:
        meta = _meta(arr.PASSED, None, None, False, 'ok', plan)
        return compose(now, [cruise_from(now, start, limits)], limits, horizon, planner, **meta)
    if plan.case == arr.CRUISE:
        meta = _meta(arr.CRUISE, plan.t_e, plan.v_e, False, 'ok', plan)
        return compose(now, [plan.earliest], limits, horizon, planner, **meta)
    if plan.case == arr.CUBIC:
        cubic = Cubic.between(now, plan.t_p - now, ego.s, ego.v, limits.stop_line, plan.v_p)
        after = cruise_from(plan.t_p, Kinematic(limits.stop_line, plan.v_p,
                                                cubic.accel_at(cubic.T)), limits)
        meta = _meta(arr.CUBIC, plan.t_p, plan.v_p, False, 'ok', plan,
                     a_jump=cubic.accel_at(0.0) - ego.a)
        return compose(now, [cubic, after], limits, horizon, planner, **meta)
    if plan.case == arr.HOLD:
        return _stop_and_restart(ego, now, limits, horizon, planner, plan, arr.HOLD, None)
    return _stop_and_restart(ego, now, limits, horizon, planner, plan, plan.case,
                             plan.t_depart)


class AnalyticalPlanner(PlannerPlugin):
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

    def plan(self, ego, signal, now):
        return analytical_plan(ego, signal, now, self.limits, float(self.params['horizon']),
                               self.name, float(self.params['window_margin']))
