"""The plan contract: what any plugin's plan must be before the bench publishes it.

The bench runs planners it did not write, so a returned plan is checked here, in the cycle
core that the node and the lockstep share (cycle.PlannerCycle), before it can reach the
tracker. A plan that breaks a rule is replaced by the bench's own fallback (the
stop-and-go benchmark, which stops at the line unless the signal lets the car cross), and
the broken rule is the fallback's cause on /planning/status and in the report.

| rule | why |
|---|---|
| a `Trajectory` of at least 2 samples, finite, times strictly increasing | anything else cannot be published or followed |
| starts at the call's time (t[0] = now, within half a step) | the tracker follows the plan from `now` |
| on the declared step (every Δt = dt, within 1 %) | the evaluation stitches plans on that grid |
| covers `min_horizon_s`, or reaches the exit point | the tracker must not run off its end before the next plan |
| 0 ≤ v ≤ v_max, a_min ≤ a ≤ a_max (with a small tolerance) | the card's limits, which the envelope and the evaluation assume |
| position never decreases | a vehicle on an approach does not reverse |
| crosses the stop line only where the signal view's rule is not stop | red, yellow, no or stale SPaT: stop before the line |
| never reaches the lead's predicted rear in the first `lead_horizon_s` (3 s; API 3 plugins, which are told of the lead) | a plan into the car ahead; an older plugin cannot know it, and the tracker's gap layer holds it off |

The lead rule looks 3 s ahead (`LEAD_HORIZON_S`), not over the whole prediction: that is
what the tracker follows before the next plans, and where a constant-acceleration
prediction holds. Beyond it a planner may know better than the prediction: a car standing
at a red is predicted to stand for its whole 10 s, and a planner that plans behind the
queue's discharge after the green (arrival.expected_lead) would otherwise have its every
plan replaced while the queue waits (measured: 26-43 contract fallbacks per sumo-queue run
of the optimization planner with a 10 s rule). The tracker's gap layer judges the lead
at control rate whatever the plan says.

The last rule leaves the dilemma to the bench: a plan that cannot stop for a yellow is
replaced by the fallback, which brakes or, unable to stop, crosses with the flag.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from eco_common.crossing import crossing_time as motion_crossing_time
from eco_common.crossing import reached
from eco_common.lead import LeadPrediction
from eco_common.trajectory import Trajectory

from eco_planner_pkg.plugin_api import STOP, UNKNOWN_STATE, PlannerLimits, SignalView

# Slack for numerical plans (a solver's constraint tolerance, a cubic's rounding).
SPEED_TOLERANCE = 0.05     # m/s
ACCEL_TOLERANCE = 0.05     # m/s²
POSITION_TOLERANCE = 1e-3  # m a sample may fall behind the previous one
STEP_TOLERANCE = 0.01      # share of dt
LINE_TOLERANCE = 0.01      # m: a stop planned at the line is no crossing
CROSSES_ON_STOP = 'crosses_on_stop'
INTO_LEAD = 'into_lead'
LEAD_TOLERANCE = 0.05      # m: a solver's tolerance on the following constraint
LEAD_HORIZON_S = 3.0       # s of a plan the lead rule judges (see above)


@dataclass(frozen=True)
class PlanContract:
    limits: PlannerLimits
    min_horizon_s: float = 2.0
    lead_horizon_s: float = LEAD_HORIZON_S

    def problem(self, plan, now: float, view: SignalView | None = None,
                lead: LeadPrediction | None = None) -> str:
        """'' for a plan that keeps every rule, else the first broken one, short. Without
        a signal view the crossing rule is not checked, without a lead the lead rule."""
        shape = self.shape_problem(plan, now)
        if shape:
            return shape
        lim = self.limits
        t, s, v, a = plan.t, plan.s, plan.v, plan.a
        if float(t[-1]) - now < self.min_horizon_s - 1e-9 and float(s[-1]) < lim.exit_s:
            return (f'horizon({float(t[-1]) - now:.2f}s, needs {self.min_horizon_s:g}s or the '
                    'exit point)')
        if float(v.max()) > lim.v_max + SPEED_TOLERANCE:
            return f'limits(v {float(v.max()):.2f} > v_max {lim.v_max:g})'
        if float(v.min()) < -SPEED_TOLERANCE:
            return f'limits(v {float(v.min()):.2f} < 0)'
        if float(a.max()) > lim.a_max + ACCEL_TOLERANCE:
            return f'limits(a {float(a.max()):.2f} > a_max {lim.a_max:g})'
        if float(a.min()) < lim.a_min - ACCEL_TOLERANCE:
            return f'limits(a {float(a.min()):.2f} < a_min {lim.a_min:g})'
        if float(np.diff(s).min()) < -POSITION_TOLERANCE:
            return 'reverses(s decreases)'
        crossing = None if view is None else forbidden_crossing(plan, view, lim.stop_line)
        if crossing is not None:
            return (f'{CROSSES_ON_STOP}({view.phase_at(crossing)} at the line '
                    f'{crossing - now:.1f}s after the call)')
        hit = None if lead is None else lead_overlap(plan, lead, self.lead_horizon_s)
        if hit is not None:
            return f'{INTO_LEAD}({hit - now:.1f}s after the call)'
        return ''

    def shape_problem(self, plan, now: float) -> str:
        """The rules of form alone (a Trajectory, finite, increasing, from `now`, on the
        grid): '' or the first broken one. `eco-planner check` asks these of every plan,
        even one the plugin flags as its own fallback, because the bench cannot even read
        a plan that breaks them."""
        if not isinstance(plan, Trajectory):
            return f'not_a_trajectory({type(plan).__name__})'
        lim = self.limits
        t = plan.t
        if len(t) < 2:
            return f'too_short({len(t)} sample)'
        for name, values in (('t', t), ('s', plan.s), ('v', plan.v), ('a', plan.a)):
            # arrays stay writable after the constructor's check: look again
            if len(values) != len(t) or not np.all(np.isfinite(values)):
                return f'not_finite({name})'
        if np.any(np.diff(t) <= 0):
            return 'times_not_increasing'
        if not math.isclose(float(t[0]), now, abs_tol=lim.dt / 2):
            return f'start({float(t[0]) - now:+.3f}s from the call)'
        steps = np.diff(t)
        off = np.abs(steps - lim.dt) > STEP_TOLERANCE * lim.dt
        if off.any():
            return f'step({float(steps[int(np.argmax(off))]):.3f}s, declared {lim.dt:g}s)'
        return ''


def lead_overlap(plan: Trajectory, lead: LeadPrediction,
                 horizon_s: float = LEAD_HORIZON_S) -> float | None:
    """The first planned time, within the lead's prediction and `horizon_s` of the plan's
    start, at which the plan's front reaches the lead's rear (an overlap), or None."""
    inside = plan.t <= min(lead.end_time, float(plan.t[0]) + horizon_s)
    if not inside.any():
        return None
    t = plan.t[inside]
    gap = lead.positions(t) - plan.s[inside]
    hit = np.flatnonzero(gap < -LEAD_TOLERANCE)
    return float(t[hit[0]]) if len(hit) else None


def forbidden_crossing(plan: Trajectory, view: SignalView, line: float) -> float | None:
    """When `plan` passes `line` where `view` forbids it (the contract's last rule), or
    None; a planner asks it too, to flag its own plan as a fallback."""
    crossing = crossing_time(plan, line)
    return crossing if crossing is not None and forbids_crossing(view, crossing) else None


def forbids_crossing(view: SignalView, t: float) -> bool:
    """The view forbids crossing at t: a known stop phase (red, yellow), or no usable SPaT
    at all. Beyond a valid document's last event the plugin's own extrapolation stands."""
    if view.stale or not view.valid:
        return True
    return view.phase_at(t) != UNKNOWN_STATE and view.rule_at(t) == STOP


def crossing_time(plan: Trajectory, line: float) -> float | None:
    """When the plan passes `line` + LINE_TOLERANCE (eco_common.crossing's comparison: a
    stop planned on the line, to a solver's tolerance, does not); None if it never does or
    starts past it already."""
    beyond = line + LINE_TOLERANCE
    if reached(float(plan.s[0]), beyond):
        return None
    return motion_crossing_time(plan.t, plan.s, beyond, plan.v)
