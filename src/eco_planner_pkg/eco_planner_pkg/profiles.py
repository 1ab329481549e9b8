"""Jerk-limited motion primitives in closed form: piecewise-constant-jerk profiles.

All planners build their non-optimised pieces from these: the earliest-arrival profile,
the stop-and-go driver, the analytical plugin's bounded stop fallback. A profile is a start
state plus (jerk, duration) segments; after the last segment the acceleration is held.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_DECEL = 0.05  # m/s², the gentlest deceleration an exact stop at a line is searched from

@dataclass(frozen=True)
class Segment:
    jerk: float
    duration: float


@dataclass(frozen=True)
class Kinematic:
    s: float
    v: float
    a: float


def advance(state: Kinematic, jerk: float, tau: float) -> Kinematic:
    """Exact state after `tau` seconds of constant jerk."""
    s, v, a = state.s, state.v, state.a
    return Kinematic(s + v * tau + a * tau * tau / 2 + jerk * tau ** 3 / 6,
                     v + a * tau + jerk * tau * tau / 2,
                     a + jerk * tau)


class Profile:
    """A piecewise-constant-jerk motion starting at time t0 in state `start`."""

    def __init__(self, t0: float, start: Kinematic, segments: list[Segment]):
        self.t0 = t0
        self.start = start
        self.segments = [seg for seg in segments if seg.duration > 1e-12]
        knots = [start]
        times = [t0]
        for seg in self.segments:
            knots.append(advance(knots[-1], seg.jerk, seg.duration))
            times.append(times[-1] + seg.duration)
        self.knot_states = knots
        self.knot_times = np.array(times)

    @property
    def end_time(self) -> float:
        return float(self.knot_times[-1])

    @property
    def end_state(self) -> Kinematic:
        return self.knot_states[-1]

    def state_at(self, t: float) -> Kinematic:
        i = int(np.searchsorted(self.knot_times, t, side='right')) - 1
        i = max(0, i)
        if i >= len(self.segments):
            end = self.knot_states[-1]
            return advance(end, 0.0, t - self.end_time)
        return advance(self.knot_states[i], self.segments[i].jerk, t - self.knot_times[i])

    def evaluate(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s, v, a at the given times (vectorised); before t0 the start state is held."""
        times = np.asarray(times, dtype=float)
        idx = np.clip(np.searchsorted(self.knot_times, times, side='right') - 1,
                      0, len(self.knot_states) - 1)
        s0 = np.array([k.s for k in self.knot_states])[idx]
        v0 = np.array([k.v for k in self.knot_states])[idx]
        a0 = np.array([k.a for k in self.knot_states])[idx]
        jerks = np.array([seg.jerk for seg in self.segments] + [0.0])[idx]
        tau = np.maximum(times - self.knot_times[idx], 0.0)
        s = s0 + v0 * tau + a0 * tau ** 2 / 2 + jerks * tau ** 3 / 6
        v = v0 + a0 * tau + jerks * tau ** 2 / 2
        a = a0 + jerks * tau
        return s, v, a

    def time_at_position(self, x: float) -> float | None:
        """First time the profile reaches position x (it must be non-decreasing in s)."""
        if self.start.s >= x:
            return self.t0
        for i, seg in enumerate(self.segments):
            if self.knot_states[i + 1].s >= x:
                return self.knot_times[i] + _bisect_segment(self.knot_states[i], seg.jerk,
                                                            seg.duration, x)
        end = self.end_state
        if abs(end.a) > 1e-9:
            # beyond the last knot the acceleration is held: solve the quadratic, in the
            # form without cancellation (end.a is often tiny: a ramp ending at ~0)
            disc = end.v ** 2 + 2 * end.a * (x - end.s)
            if disc < 0:
                return None
            denom = end.v + math.sqrt(disc)
            if denom <= 0:
                return None
            return self.end_time + 2 * (x - end.s) / denom
        if end.v <= 1e-9:
            return None
        return self.end_time + (x - end.s) / end.v


def _bisect_segment(state: Kinematic, jerk: float, duration: float, x: float) -> float:
    lo, hi = 0.0, duration
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if advance(state, jerk, mid).s < x:
            lo = mid
        else:
            hi = mid
    return hi


def speed_change(v0: float, a0: float, v_target: float, a_up: float, a_down: float,
                 jerk: float) -> list[Segment]:
    """Time-optimal jerk-limited change of speed to v_target, ending with zero acceleration.

    a_up, a_down: magnitudes of the largest acceleration and deceleration; jerk: magnitude.
    The profile is ramp - hold - ramp (or ramp - ramp when the change is small).
    """
    v_release = v0 + a0 * abs(a0) / (2 * jerk)   # speed if the acceleration is released now
    sign = 1.0 if v_target >= v_release else -1.0
    a_lim = a_up if sign > 0 else a_down
    a_start = sign * a0
    dv = sign * (v_target - v0)
    peak_sq = (2 * jerk * dv + a_start * a_start) / 2
    peak = math.sqrt(max(peak_sq, 0.0))
    hold = 0.0
    if peak > a_lim:
        peak = max(a_lim, a_start)
        hold = max((dv - (2 * peak * peak - a_start * a_start) / (2 * jerk)) / peak, 0.0)
    rise = max((peak - a_start) / jerk, 0.0)
    fall = peak / jerk
    return [Segment(sign * jerk, rise), Segment(0.0, hold), Segment(-sign * jerk, fall)]


def stop_segments(v0: float, a0: float, decel: float, jerk: float) -> list[Segment]:
    """Jerk-limited stop from (v0, a0) with deceleration magnitude at most `decel`."""
    return speed_change(v0, a0, 0.0, a_up=decel, a_down=decel, jerk=jerk)


def stop_distance(v0: float, a0: float, decel: float, jerk: float) -> float:
    prof = Profile(0.0, Kinematic(0.0, v0, a0), stop_segments(v0, a0, decel, jerk))
    return prof.end_state.s


def decel_for_distance(v0: float, a0: float, distance: float, decel_min: float,
                       decel_max: float, jerk: float) -> float | None:
    """The deceleration magnitude (in [decel_min, decel_max]) that stops in `distance`.

    None when even decel_max cannot stop in time. When decel_min already stops short of
    `distance`, decel_min is returned (the caller should keep going a little longer).
    """
    if stop_distance(v0, a0, decel_max, jerk) > distance + 1e-9:
        return None
    if stop_distance(v0, a0, decel_min, jerk) <= distance:
        return decel_min
    lo, hi = decel_min, decel_max  # stop distance decreases as the deceleration grows
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if stop_distance(v0, a0, mid, jerk) > distance:
            lo = mid
        else:
            hi = mid
    return hi
