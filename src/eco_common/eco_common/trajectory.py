"""The typed plan that planners produce and trackers and evaluators consume, and the
odometry sample that the bridge produces and the SPaT generator and supervisor consume."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class OdomSample:
    """One odometry measurement: ROS time t (s), s along the approach (m), v (m/s), a (m/s²)."""
    t: float
    s: float
    v: float
    a: float = 0.0

    @property
    def valid(self) -> bool:
        return math.isfinite(self.t) and math.isfinite(self.s) and math.isfinite(self.v)


@dataclass(frozen=True)
class EgoState:
    """Vehicle state along the approach: s (m, 0 at zone entry), v (m/s), a (m/s²)."""
    s: float
    v: float
    a: float = 0.0
    stamp: float = 0.0  # ROS time (s) of the measurement


@dataclass(frozen=True)
class Trajectory:
    """Sampled plan: s, v, a at absolute ROS times `t` (strictly increasing).

    `stamp` is the planning time t of J*_t; `t[0]` is normally equal to it.
    """
    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    stamp: float
    planner: str = ''
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.t)
        if n < 1 or not (len(self.s) == len(self.v) == len(self.a) == n):
            raise ValueError('trajectory arrays must be non-empty and of equal length')
        if n > 1 and (np.diff(self.t) <= 0).any():
            raise ValueError('trajectory times must be strictly increasing')
        for name in ('t', 's', 'v', 'a'):   # the array methods: a third of np.all's time
            if not np.isfinite(getattr(self, name)).all():
                raise ValueError(f'trajectory {name} contains NaN or inf')

    @classmethod
    def from_arrays(cls, t, s, v, a, stamp: float, planner: str = '', **meta) -> Trajectory:
        as_f = lambda x: np.asarray(x, dtype=float).reshape(-1)  # noqa: E731
        return cls(as_f(t), as_f(s), as_f(v), as_f(a), float(stamp), planner, dict(meta))

    def __len__(self) -> int:
        return len(self.t)

    @property
    def end_time(self) -> float:
        return float(self.t[-1])

    def sample(self, when: float) -> EgoState:
        """Linear interpolation at absolute time `when`, clamped to the plan's ends."""
        s = float(np.interp(when, self.t, self.s))
        v = float(np.interp(when, self.t, self.v))
        a = float(np.interp(when, self.t, self.a))
        return EgoState(s=s, v=v, a=a, stamp=when)

    def window(self, t_from: float, t_to: float) -> Trajectory:
        """The part of the plan within [t_from, t_to], with interpolated end points."""
        inner = (self.t > t_from) & (self.t < t_to)
        times = np.concatenate(([t_from], self.t[inner], [t_to]))
        times = np.clip(times, self.t[0], self.t[-1])
        times = np.unique(times)
        return Trajectory.from_arrays(
            times, np.interp(times, self.t, self.s), np.interp(times, self.t, self.v),
            np.interp(times, self.t, self.a), self.stamp, self.planner, **self.meta)
