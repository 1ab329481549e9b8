"""Synthetic reference plans for closed-loop checks, in times relative to t0 (s = 0).

Built from eco_common only: the tracker does not import the planner. The real planners'
scenario-1 plans are made in eco_bringup.tracker_bench, which may import every package.

Synthetic profiles are built from cosine speed transitions (continuous acceleration,
bounded jerk), so they are exactly what a smooth planner produces and their distances
are known in closed form: a transition from v1 to v2 over T covers (v1 + v2)/2 · T.
"""
from __future__ import annotations

import numpy as np
from eco_common.trajectory import Trajectory

DT = 0.1
STOP_LINE = 160.0
RED_S = 34.8  # scenario-1 red from t0
ENTRY_SPEED = 5.0


def speed_profile(segments: list[tuple[float, float]], v0: float, horizon: float,
                  dt: float = DT) -> Trajectory:
    """segments: (duration, speed at its end); a cosine transition each, then cruise."""
    t = np.arange(0.0, horizon + 1e-9, dt)
    v = np.full_like(t, np.nan)
    a = np.zeros_like(t)
    start, v_from = 0.0, v0
    for duration, v_to in segments:
        inside = (t >= start) & (t < start + duration)
        phase = (t[inside] - start) / duration
        v[inside] = v_from + (v_to - v_from) * 0.5 * (1.0 - np.cos(np.pi * phase))
        a[inside] = (v_to - v_from) * np.pi / (2.0 * duration) * np.sin(np.pi * phase)
        start, v_from = start + duration, v_to
    v[t >= start] = v_from
    s = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)))
    return Trajectory.from_arrays(t, s, v, a, 0.0, 'synthetic')


def synthetic_eco_plan(horizon: float = 60.0) -> Trajectory:
    """Slow down to arrive at the stop line as the scenario-1 red ends, then speed up.

    5 → v1 over 6 s, cruise 18.8 s, v1 → 8 m/s over 10 s: 55 + 26.8·v1 = 160 m at 34.8 s.
    """
    v1 = (STOP_LINE - 55.0) / 26.8
    return speed_profile([(6.0, v1), (18.8, v1), (10.0, 8.0), (4.0, 10.0)], 5.0, horizon)


def extend_at_constant_speed(plan: Trajectory, until: float, dt: float = DT) -> Trajectory:
    """The plan continued at its final speed up to `until` (Trajectory.sample clamps s at
    the end of a plan, which would read as a stop there)."""
    if plan.end_time >= until:
        return plan
    extra = np.arange(plan.end_time + dt, until + 1e-9, dt)
    v_end = float(plan.v[-1])
    return Trajectory.from_arrays(
        np.concatenate((plan.t, extra)),
        np.concatenate((plan.s, plan.s[-1] + v_end * (extra - plan.end_time))),
        np.concatenate((plan.v, np.full_like(extra, v_end))),
        np.concatenate((plan.a, np.zeros_like(extra))), plan.stamp, plan.planner,
        **plan.meta)
