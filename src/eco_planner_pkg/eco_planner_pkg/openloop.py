"""Rolling-horizon runs with perfect tracking, and plan checks (tests, benchmark, sweeps).

Perfect tracking: the state at the next planning time is the current plan sampled there.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from eco_common.crossing import crossing_time
from eco_common.trajectory import EgoState, Trajectory

from eco_planner_pkg.plugin_api import GO, STATE_RULES, PlannerLimits, PlannerPlugin, SignalView

TOL_V = 1e-3
TOL_A = 1e-3
TOL_J = 1e-2


@dataclass
class OpenLoopRun:
    t: list[float] = field(default_factory=list)
    s: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)
    a: list[float] = field(default_factory=list)
    plans: list[Trajectory] = field(default_factory=list)
    views: list[SignalView] = field(default_factory=list)

    def arrays(self):
        return tuple(np.asarray(x) for x in (self.t, self.s, self.v, self.a))

    def crossing_time(self, stop_line: float) -> float | None:
        return crossing_time(np.asarray(self.t), np.asarray(self.s), stop_line,
                             np.asarray(self.v))


def run_open_loop(planner: PlannerPlugin, view_at: Callable[[float, EgoState], SignalView],
                  start: EgoState, limits: PlannerLimits, period: float | None = None,
                  max_time: float = 200.0) -> OpenLoopRun:
    """Replan every `period` (default dt) until exit_s; view_at(now, ego) gives the SPaT."""
    period = limits.dt if period is None else period
    run = OpenLoopRun()
    ego = start
    now = start.stamp
    while now - start.stamp <= max_time:
        view = view_at(now, ego)
        plan = planner.plan(ego, view, now)
        run.plans.append(plan)
        run.views.append(view)
        run.t.append(now)
        run.s.append(ego.s)
        run.v.append(ego.v)
        run.a.append(ego.a)
        if ego.s >= limits.exit_s:
            break
        now = round(now + period, 9)
        ego = plan.sample(now)
    return run


def bound_problems(t, s, v, a, limits: PlannerLimits, check_jerk: bool = True) -> list[str]:
    """Bounds and finiteness of a sampled motion."""
    out = []
    for name, arr in (('t', t), ('s', s), ('v', v), ('a', a)):
        if not np.all(np.isfinite(arr)):
            out.append(f'{name} has NaN/inf')
    if out:
        return out
    if np.min(v) < -TOL_V:
        out.append(f'speed {np.min(v):.4f} < 0')
    if np.max(v) > limits.v_max + TOL_V:
        out.append(f'speed {np.max(v):.4f} > v_max {limits.v_max}')
    if np.min(a) < limits.a_min - TOL_A or np.max(a) > limits.a_max + TOL_A:
        out.append(f'acceleration [{np.min(a):.4f}, {np.max(a):.4f}] outside limits')
    if np.any(np.diff(s) < -1e-6):
        out.append('position decreases')
    if check_jerk and len(t) > 1:
        j = np.diff(a) / np.diff(t)
        if np.min(j) < limits.j_min - TOL_J or np.max(j) > limits.j_max + TOL_J:
            out.append(f'jerk [{np.min(j):.4f}, {np.max(j):.4f}] outside limits')
    return out


def crossing_problem(t_cross: float | None, view: SignalView, allow_yellow: bool = False) -> str | None:
    """Why crossing the stop line at t_cross is not allowed by `view` (None if it is)."""
    if t_cross is None:
        return None
    # 1 ms: a crossing exactly at the start of green, estimated between samples
    state = view.phase_at(t_cross + 1e-3)
    rule = STATE_RULES.get(state)
    if rule == GO or (allow_yellow and state == 'yellow'):
        return None
    if rule is not None and rule != GO and state in ('flashing_red', 'dark'):
        return None  # stop-then-proceed: checked by the stop itself
    return f'crosses the stop line at {t_cross:.2f} s in state {state!r}'
