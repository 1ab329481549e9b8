"""When a motion crossed a position x: the one definition every package uses.

The comparison: the motion has reached x at a sample with s >= x - ε (ε =
POSITION_TOLERANCE_M, so that a plan landing on a line to rounding error counts as being
on it). The crossing is the first such sample, its time interpolated between it and the
sample before (linear in position; with the speeds given, along the constant acceleration
they imply, which is exact for a constant-acceleration motion, the odometry case).
One case is different: a sampled motion that stands on x (a stop planned at the line: the
sample on x is followed by another on x, or, where speeds are given, its speed is at most
STANDING_SPEED_MPS) has not crossed it until it leaves. Its crossing is the first sample
past x (the samples cannot say when in that step it left), or never if it is still
standing there at the end. docs/METHOD.md, "Crossing a position".
"""
from __future__ import annotations

import math

import numpy as np

from eco_common.trajectory import OdomSample

POSITION_TOLERANCE_M = 1e-6
STANDING_SPEED_MPS = 1e-3


def reached(s, x: float):
    """Whether position(s) `s` have reached `x` (the one comparison; works on arrays)."""
    return s >= x - POSITION_TOLERANCE_M


def on(s, x: float):
    """Whether position(s) `s` stand on `x`: reached it and not past it."""
    return reached(s, x) & reached(x, s)


def _between(t0: float, s0: float, t1: float, s1: float, x: float,
             v0: float | None = None, v1: float | None = None) -> float:
    """Crossing time of x between a sample that has not reached it and one that has."""
    dt = t1 - t0
    if dt <= 0.0:
        return t1
    gap = x - s0
    tau = None
    if v0 is not None and v1 is not None:
        # s(t) = s0 + v0 τ + a τ² / 2 with a = (v1 - v0) / dt, the cancellation-free root
        accel = (v1 - v0) / dt
        disc = v0 * v0 + 2.0 * accel * gap
        if disc >= 0.0:
            denom = v0 + math.sqrt(disc)
            if denom > 0.0:
                tau = 2.0 * gap / denom
    if tau is None or not 0.0 <= tau <= dt:
        # linear in position; also where the speeds do not explain the positions (noise)
        ds = s1 - s0
        tau = dt * gap / ds if ds > 0.0 else dt
    return t0 + min(max(tau, 0.0), dt)


def crossing_between(before: OdomSample, after: OdomSample, x: float) -> float:
    """When the vehicle reached x between two odometry samples: `before` has not reached
    it, `after` has (the caller checks both with `reached`)."""
    return _between(before.t, before.s, after.t, after.s, x, before.v, after.v)


def crossing_time(t, s, x: float, v=None) -> float | None:
    """When the sampled motion (t, s[, v]) crossed x; None when it never does. Pass the
    speeds where a motion may end standing on x (plans): without them only a second
    sample on x shows that it stands there.

    A motion that has reached x at its first sample (and does not stand on it) crossed at
    or before it: t[0].
    """
    s = np.asarray(s, dtype=float)
    hits = np.nonzero(reached(s, x))[0]
    if len(hits) == 0:
        return None
    i = int(hits[0])
    standing = on(s[i], x) and ((i + 1 < len(s) and on(s[i + 1], x)) or (
        v is not None and abs(float(v[i])) <= STANDING_SPEED_MPS))
    if standing:
        past = np.nonzero(~reached(x, s[i:]))[0]  # standing on x: the first sample past it
        return float(t[i + int(past[0])]) if len(past) else None
    if i == 0:
        return float(t[0])
    speeds = (float(v[i - 1]), float(v[i])) if v is not None else (None, None)
    return float(_between(float(t[i - 1]), float(s[i - 1]), float(t[i]), float(s[i]), x,
                          *speeds))
