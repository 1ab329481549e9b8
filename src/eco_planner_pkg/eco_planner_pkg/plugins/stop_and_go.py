"""Stop-and-go: the benchmark drive J^B, as a plugin and as an offline regenerator.

The driver only looks at the light as it is *now* (no prediction), like a conventional
driver: it cruises towards v_exp with a jerk-limited speed change; when the light forbids
crossing and the remaining distance is just what a stop at `comfort_decel` needs, it brakes
to stop exactly at the stop line (deceleration solved in closed form, at most |a_min|);
it waits, and leaves at v_exp when the light allows it. Yellow it cannot stop for within
|a_min| is crossed (dilemma zone; flagged `fallback:red_light_entry` if that yellow ends
before the line is reached); red it cannot stop for is a flagged emergency stop.
flashing_red and dark: stop, wait `stop_dwell`, proceed.

The plugin runs this driver forward over the predicted SPaT; `simulate_benchmark` runs it
over a recorded SPaT timeline, using at each time the latest document received at or
before that time, so the evaluator regenerates J^B deterministically from a bag.
"""
from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from eco_common.lead import FOLLOW_MIN_GAP_M, FOLLOW_TIME_GAP_S
from eco_common.params import ParamSpec
from eco_common.spat_codec import SpatDocument
from eco_common.trajectory import EgoState, Trajectory

from eco_planner_pkg.arrival import PASS_MARGIN, physical_start
from eco_planner_pkg.composite import cruise_from, cut_at_exit, flag_if_out_of_bounds
from eco_planner_pkg.contract import forbidden_crossing
from eco_planner_pkg.plugin_api import (
    GO,
    META_CASE,
    META_FALLBACK,
    META_STATUS,
    META_T_ARRIVAL,
    META_V_ARRIVAL,
    STATE_RULES,
    STOP,
    STOP_THEN_PROCEED,
    PlannerLimits,
    PlannerPlugin,
    SignalView,
)
from eco_planner_pkg.profiles import (
    MIN_DECEL,
    Kinematic,
    Profile,
    decel_for_distance,
    stop_distance,
    stop_segments,
)

NAME = 'stop_and_go'
CRUISING, BRAKING, STOPPED, EMERGENCY = 'cruising', 'braking', 'stopped', 'emergency'
ENTERS_ON_STOP = 'enters_on_stop'  # flag: the plan enters where the view forbids it
STOP_TOLERANCE = 0.3    # m before the line that counts as "at the line"


@dataclass(frozen=True)
class DriverSettings:
    comfort_decel: float = 1.5   # m/s², deceleration that starts the braking
    stop_dwell: float = 2.0      # s at the line for flashing red / dark


# LeadAt(t) -> (rear s, v) of the vehicle ahead at t, or None on a free road
LeadAt = Callable[[float], 'tuple[float, float] | None']


def follow_accel(s: float, v: float, lead_s: float, lead_v: float, limits: PlannerLimits,
                 settings: DriverSettings) -> float:
    """The intelligent driver model's acceleration behind a lead (Treiber, Hennecke and
    Helbing 2000) with the bench's following rule as its desired gap: d0 + h·v, plus the
    braking term v·Δv/(2·sqrt(a_max·b)). A conventional driver's car following, which the
    benchmark drive J^B keeps so that R and G compare planners behind the same lead."""
    gap = max(lead_s - s, 1e-3)
    desired = FOLLOW_MIN_GAP_M + max(0.0, v * FOLLOW_TIME_GAP_S + v * (v - lead_v) / (
        2.0 * (limits.a_max * settings.comfort_decel) ** 0.5))
    return limits.a_max * (1.0 - (v / limits.v_exp) ** 4 - (desired / gap) ** 2)


@dataclass
class DriveResult:
    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    t_arrival: float | None
    v_arrival: float | None
    stopped: bool
    emergency: bool
    red_entry: bool = False
    followed: bool = False   # a step followed the lead (its jerk is the driver model's)

    @property
    def flagged(self) -> bool:
        return self.emergency or self.red_entry

    @property
    def status(self) -> str:
        if self.emergency:
            return 'fallback:emergency_stop'
        return 'fallback:red_light_entry' if self.red_entry else 'ok'


def drive(start: EgoState, t0: float, phase_at: Callable[[float], str], limits: PlannerLimits,
          settings: DriverSettings, t_end: float, end_s: float,
          lead_at: LeadAt | None = None) -> DriveResult:
    """Run the stop-and-go driver on the grid t0 + k dt until s >= end_s or t_end.

    phase_at(t) is the SPaT state the driver sees at time t ('unknown' is treated as red).
    lead_at(t), where given, is the vehicle ahead: a step whose planned acceleration would
    exceed the car-following one (`follow_accel`) takes that instead, inside
    [a_min, a_max], and the driver then cruises on from where it got to.
    """
    dt = limits.dt
    jerk = limits.jerk
    b_max = -limits.a_min
    v0, a0 = physical_start(start.v, start.a, limits)
    state = Kinematic(start.s, v0, a0)
    mode = CRUISING
    profile = cruise_from(t0, state, limits)
    stopped_since = None
    dwell_done = False
    ts, ss, vs, as_ = [], [], [], []
    t_arrival = v_arrival = None
    ever_stopped = emergency = red_entry = followed = False
    n_max = int(round((t_end - t0) / dt))
    for k in range(n_max + 1):
        t = t0 + k * dt
        ts.append(t)
        ss.append(state.s)
        vs.append(state.v)
        as_.append(state.a)
        if (state.s >= end_s and k > 0) or k == n_max:
            break
        d = limits.stop_line - state.s
        before_line = d > -PASS_MARGIN
        rule = STATE_RULES.get(phase_at(t), STOP) if before_line else GO
        if rule == STOP_THEN_PROCEED and dwell_done:
            rule = GO
        if rule == GO:
            if mode != CRUISING:
                mode = CRUISING
                profile = cruise_from(t, state, limits)
        elif mode == STOPPED:
            if rule == STOP_THEN_PROCEED and t - stopped_since >= settings.stop_dwell - 1e-9:
                dwell_done = True
                mode = CRUISING
                profile = cruise_from(t, state, limits)
        elif mode == CRUISING and d <= STOP_TOLERANCE and state.v <= 1e-9 \
                and state.a <= 1e-9:
            # standing at the line (within STOP_TOLERANCE): wait there, do not creep on
            mode = STOPPED
            stopped_since = t
            ever_stopped = True
            profile = Profile(t, state, [])
        elif mode == CRUISING:
            # a cheap bound first (valid without a rising acceleration, whose ramp-down
            # adds distance): the exact stop distance is only needed near the line
            if state.a > 0.0 or d <= state.v ** 2 / (2 * settings.comfort_decel) + state.v * (
                    2 * settings.comfort_decel / jerk + dt) + 1.0:
                needed = stop_distance(state.v, state.a, settings.comfort_decel, jerk)
                if d <= needed + state.v * dt + 1e-6 or _too_late_after_step(
                        profile.state_at(t + dt), limits.stop_line, b_max, jerk):
                    decel = decel_for_distance(state.v, state.a, d, MIN_DECEL, b_max, jerk)
                    if decel is not None:
                        mode = BRAKING
                        profile = Profile(t, state, stop_segments(state.v, state.a, decel, jerk))
                    elif phase_at(t) != 'yellow':
                        mode = EMERGENCY
                        emergency = True
                        profile = Profile(t, state, stop_segments(state.v, state.a, b_max, jerk))
        nxt = profile.state_at(t + dt)
        if mode in (BRAKING, EMERGENCY) and t + dt >= profile.end_time - 1e-9:
            end = profile.end_state
            # an exact stop lands on the line to ~1e-9 m; keep it on the near side of it
            s_end = min(end.s, limits.stop_line) if mode == BRAKING else end.s
            nxt = Kinematic(s_end, 0.0, 0.0)
        nxt = Kinematic(nxt.s, max(nxt.v, 0.0), nxt.a)
        ahead = lead_at(t) if lead_at is not None else None
        if ahead is not None:
            a_follow = follow_accel(state.s, state.v, ahead[0], ahead[1], limits, settings)
            a_step = (nxt.v - state.v) / dt
            if a_follow < a_step:
                a = max(a_follow, limits.a_min)
                v_next = max(state.v + a * dt, 0.0)
                moved = (state.v + v_next) / 2 * dt
                nxt = Kinematic(state.s + moved, v_next, a if v_next > 0 else 0.0)
                followed = True
                if mode == STOPPED:
                    mode = CRUISING
                if mode == CRUISING:
                    profile = cruise_from(t + dt, nxt, limits)
                elif mode in (BRAKING, EMERGENCY):
                    # the stop for the light goes on from here, no later than planned
                    mode = CRUISING
                    profile = cruise_from(t + dt, nxt, limits)
        if mode in (BRAKING, EMERGENCY) and nxt.v <= 1e-9:
            mode = STOPPED
            stopped_since = t + dt
            ever_stopped = True
            profile = Profile(t + dt, nxt, [])
        if mode == STOPPED and limits.stop_line - nxt.s > STOP_TOLERANCE and rule != GO:
            # stopped short of the line: roll up to it
            mode = CRUISING
            profile = cruise_from(t + dt, nxt, limits)
        if t_arrival is None and state.s <= limits.stop_line < nxt.s:
            frac = (limits.stop_line - state.s) / max(nxt.s - state.s, 1e-12)
            t_arrival = float(t + frac * dt)
            v_arrival = float(state.v + frac * (nxt.v - state.v))
            crossed_in = phase_at(t_arrival)
            if STATE_RULES.get(crossed_in, STOP) == STOP and crossed_in != 'yellow':
                # entered on a yellow it could not stop for, which ended before the line
                red_entry = True
        state = nxt
    return DriveResult(np.array(ts), np.array(ss), np.array(vs), np.array(as_), t_arrival,
                       v_arrival, ever_stopped, emergency, red_entry, followed)


def _too_late_after_step(ahead: Kinematic, stop_line: float, b_max: float,
                         jerk: float) -> bool:
    """Whether, one more step on, not even |a_min| stops before the line. At low speed with
    a rising acceleration (leaving a stop short of the line) the comfort rule's one-step
    margin v dt misses how fast the jerk-limited stop distance grows, and the driver ran
    through a red it could have stopped for."""
    return stop_distance(ahead.v, ahead.a, b_max, jerk) > stop_line - ahead.s + 1e-9


def _to_trajectory(res: DriveResult, stamp: float, limits: PlannerLimits,
                   planner: str = NAME) -> Trajectory:
    meta = {META_CASE: 'stop' if res.stopped else 'cruise', META_T_ARRIVAL: res.t_arrival,
            META_V_ARRIVAL: res.v_arrival, META_FALLBACK: res.flagged, META_STATUS: res.status}
    traj = Trajectory.from_arrays(res.t, res.s, res.v, res.a, stamp, planner, **meta)
    # behind a lead the driver model's jerk is its own (a braking lead is not waited for)
    return flag_if_out_of_bounds(cut_at_exit(traj, limits), limits,
                                 check_jerk=not res.followed)


class _Timeline:
    """The latest SPaT document received at or before a time, as a SignalView."""

    def __init__(self, timeline: list[tuple[float, SpatDocument]], group_id: int | None,
                 conservative: bool):
        ordered = sorted(timeline, key=lambda item: item[0])
        self.times = [t for t, _ in ordered]
        self.views = [SignalView(doc, group_id, conservative) for _, doc in ordered]

    def phase_at(self, t: float) -> str:
        i = bisect.bisect_right(self.times, t + 1e-9) - 1
        return self.views[i].phase_at(t) if i >= 0 else 'unknown'


def simulate_benchmark(spat_timeline: list[tuple[float, SpatDocument]], start: EgoState,
                       end_s: float, limits: PlannerLimits, dt: float = 0.1, *,
                       group_id: int | None = None, conservative: bool = False,
                       comfort_decel: float = DriverSettings.comfort_decel,
                       stop_dwell: float = DriverSettings.stop_dwell,
                       time_limit: float = 600.0,
                       lead_at: LeadAt | None = None) -> Trajectory:
    """Regenerate J^B offline: stop-and-go with perfect tracking from `start` to end_s.

    spat_timeline: (receive time, document) pairs; start.stamp is the start time.
    lead_at: the vehicle ahead as it drove (eco_common.lead.LeadTrack.at), which the
    benchmark driver follows as the tested one had to.
    """
    if abs(limits.dt - dt) > 1e-12:
        limits = PlannerLimits(**{**limits.as_dict(), 'dt': dt})
    timeline = _Timeline(spat_timeline, group_id, conservative)
    settings = DriverSettings(comfort_decel, stop_dwell)
    res = drive(start, start.stamp, timeline.phase_at, limits, settings,
                start.stamp + time_limit, end_s, lead_at)
    traj = Trajectory.from_arrays(res.t, res.s, res.v, res.a, start.stamp, NAME,
                                  case='stop' if res.stopped else 'cruise',
                                  t_arrival=res.t_arrival, v_arrival=res.v_arrival,
                                  fallback=res.flagged, status=res.status)
    return traj


class StopAndGoPlanner(PlannerPlugin):
    name = NAME
    parameters = (  # read-only: configure() reads them once
        ParamSpec('horizon', 60.0, 'plan length (s); the plan also ends past exit_s', 5.0, 600.0,
                  read_only=True),
        ParamSpec('comfort_decel', 1.5,
                  'deceleration (m/s², positive) at which the driver starts braking for a '
                  'red; the stop itself may use up to |a_min|', 0.1, 10.0, read_only=True),
        ParamSpec('stop_dwell', 2.0, 'wait at the line for flashing red / dark (s)', 0.0, 30.0,
                  read_only=True),
    )

    def configure(self, params):
        self._apply_params(params)
        self.settings = DriverSettings(float(self.params['comfort_decel']),
                                       float(self.params['stop_dwell']))

    def reset(self):
        pass

    def plan(self, ego, signal, now, lead=None):
        res = drive(ego, now, signal.phase_at, self.limits, self.settings,
                    now + float(self.params['horizon']), self.limits.exit_s,
                    None if lead is None else lead.at)
        traj = _to_trajectory(res, now, self.limits)
        crossing = None if traj.meta[META_FALLBACK] else forbidden_crossing(
            traj, signal, self.limits.stop_line)
        if crossing is not None:
            # the driver enters where a plan may not (a yellow that begins as it reaches
            # the line, in the dilemma zone): a real driver's choice, flagged as such
            meta = {**traj.meta, META_FALLBACK: True,
                    META_STATUS: f'fallback:{ENTERS_ON_STOP}({signal.phase_at(crossing)})'}
            traj = Trajectory(traj.t, traj.s, traj.v, traj.a, traj.stamp, traj.planner, meta)
        return traj
