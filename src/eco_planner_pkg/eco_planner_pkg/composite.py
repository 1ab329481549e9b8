"""Stitch motion pieces (profiles, cubics, waits) into a sampled Trajectory.

Times are absolute ROS times: t_k = now + k dt. The plan ends one sample after the vehicle
passes exit_s, or at the horizon.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from eco_common.trajectory import EgoState, Trajectory

from eco_planner_pkg.arrival import physical_start
from eco_planner_pkg.openloop import bound_problems
from eco_planner_pkg.plugin_api import PlannerLimits
from eco_planner_pkg.profiles import (
    MIN_DECEL,
    Kinematic,
    Profile,
    decel_for_distance,
    speed_change,
    stop_segments,
)


class Piece(Protocol):
    t0: float

    def evaluate(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class Wait:
    """Standing at position x from t0 on."""
    t0: float
    x: float

    def evaluate(self, times):
        n = len(np.asarray(times))
        return np.full(n, self.x), np.zeros(n), np.zeros(n)


def cruise_from(t0: float, state: Kinematic, limits: PlannerLimits) -> Profile:
    """Jerk-limited change to v_exp from `state`, then cruise."""
    jerk = limits.jerk
    v0, a0 = physical_start(state.v, state.a, limits)
    segs = speed_change(v0, a0, limits.v_exp, limits.a_max, -limits.a_min, jerk)
    return Profile(t0, Kinematic(state.s, v0, a0), segs)


@dataclass(frozen=True)
class BoundedStop:
    """A jerk-limited stop at the stop line, then standing (and with a departure time a
    restart to v_exp); `before_line` is False when even |a_min| stops past the line."""
    pieces: list
    before_line: bool
    t_depart: float | None
    t_stopped: float


def bounded_stop(ego: EgoState, now: float, limits: PlannerLimits,
                 t_depart: float | None = None) -> BoundedStop:
    """The gentlest jerk-limited stop at the line, |a_min| if even that is too late."""
    jerk = limits.jerk
    v0, a0 = physical_start(ego.v, ego.a, limits)
    d = limits.stop_line - ego.s
    decel = decel_for_distance(v0, a0, d, MIN_DECEL, -limits.a_min, jerk) if d > 0 else None
    before_line = decel is not None
    stop = Profile(now, Kinematic(ego.s, v0, a0),
                   stop_segments(v0, a0, decel if before_line else -limits.a_min, jerk))
    pieces = [stop, Wait(stop.end_time, stop.end_state.s)]
    go_at = None
    if t_depart is not None:
        go_at = max(t_depart, stop.end_time)
        pieces.append(cruise_from(go_at, Kinematic(stop.end_state.s, 0.0, 0.0), limits))
    return BoundedStop(pieces, before_line, go_at, stop.end_time)


def sample_times(now: float, limits: PlannerLimits, horizon: float) -> np.ndarray:
    n = int(round(horizon / limits.dt)) + 1
    return now + limits.dt * np.arange(n)


def compose(now: float, pieces: list[Piece], limits: PlannerLimits, horizon: float,
            planner: str, **meta) -> Trajectory:
    """Each piece is used from its t0 until the next piece's t0; the last one extrapolates."""
    times = sample_times(now, limits, horizon)
    s = np.empty_like(times)
    v = np.empty_like(times)
    a = np.empty_like(times)
    starts = [p.t0 for p in pieces] + [np.inf]
    for i, piece in enumerate(pieces):
        mask = (times >= starts[i] - 1e-9) & (times < starts[i + 1] - 1e-9)
        if i == 0:
            mask |= times < starts[0]
        if mask.any():
            s[mask], v[mask], a[mask] = piece.evaluate(times[mask])
    np.maximum(v, 0.0, out=v)
    return cut_at_exit(Trajectory.from_arrays(times, s, v, a, now, planner, **meta), limits)


def exit_length(s: np.ndarray, limits: PlannerLimits) -> int:
    """How many samples of a plan with positions s cut_at_exit keeps."""
    beyond = np.flatnonzero(s >= limits.exit_s)
    return len(s) if len(beyond) == 0 else min(max(int(beyond[0]) + 1, 2), len(s))


def cut_at_exit(traj: Trajectory, limits: PlannerLimits) -> Trajectory:
    """Drop the samples after the first one beyond exit_s (keep at least two samples)."""
    n = exit_length(traj.s, limits)
    if n >= len(traj):
        return traj
    return Trajectory(traj.t[:n], traj.s[:n], traj.v[:n], traj.a[:n], traj.stamp,
                      traj.planner, traj.meta)


def flag_if_out_of_bounds(traj: Trajectory, limits: PlannerLimits,
                          check_jerk: bool) -> Trajectory:
    """Flag a plan whose samples leave the bounds as a fallback.

    A closed-form plan leaves them only when the start state itself is outside what the
    limits can handle (e.g. v = 10 m/s with a = 2 m/s²: with |j| <= 0.5 the speed rises
    another 4 m/s whatever the plan does).
    """
    if traj.meta.get('fallback'):
        return traj
    problems = bound_problems(traj.t, traj.s, traj.v, traj.a, limits, check_jerk)
    if not problems:
        return traj
    meta = dict(traj.meta)
    meta.update(fallback=True, status='fallback:bounds_unreachable(' + '; '.join(problems) + ')')
    return Trajectory(traj.t, traj.s, traj.v, traj.a, traj.stamp, traj.planner, meta)
