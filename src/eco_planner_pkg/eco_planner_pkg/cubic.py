"""Cubic position profiles from boundary conditions (the analytical controller's pieces).

s(τ) = x0 + v0 τ + c2 τ² + c3 τ³ on [0, T]. A cubic fixes position and speed at both ends,
so it cannot also match the current acceleration: every new cubic starts with a jump in a.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eco_planner_pkg.plugin_api import PlannerLimits

TOL = 1e-6


@dataclass(frozen=True)
class Cubic:
    t0: float
    T: float
    x0: float
    v0: float
    c2: float
    c3: float

    @classmethod
    def between(cls, t0: float, T: float, x0: float, v0: float, x1: float,
                v1: float) -> Cubic:
        """The cubic from (x0, v0) at t0 to (x1, v1) at t0 + T."""
        d1 = x1 - x0 - v0 * T
        d2 = (v1 - v0) * T
        b = d2 - 2 * d1
        a = d1 - b
        return cls(t0, T, x0, v0, a / T ** 2, b / T ** 3)

    @property
    def jerk(self) -> float:
        return 6 * self.c3

    def accel_at(self, tau: float) -> float:
        return 2 * self.c2 + 6 * self.c3 * tau

    def evaluate(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = np.clip(np.asarray(times, dtype=float) - self.t0, 0.0, self.T)
        s = self.x0 + self.v0 * tau + self.c2 * tau ** 2 + self.c3 * tau ** 3
        v = self.v0 + 2 * self.c2 * tau + 3 * self.c3 * tau ** 2
        a = 2 * self.c2 + 6 * self.c3 * tau
        return s, v, a

    def speed_range(self) -> tuple[float, float]:
        candidates = [0.0, self.T]
        if abs(self.c3) > 1e-15:
            tau_star = -self.c2 / (3 * self.c3)
            if 0.0 < tau_star < self.T:
                candidates.append(tau_star)
        speeds = [self.v0 + 2 * self.c2 * t + 3 * self.c3 * t * t for t in candidates]
        return min(speeds), max(speeds)

    def violations(self, limits: PlannerLimits) -> list[str]:
        """Which bounds this cubic breaks (empty when it is feasible)."""
        out = []
        v_lo, v_hi = self.speed_range()
        if v_lo < -TOL:
            out.append(f'speed {v_lo:.3f} < 0')
        if v_hi > limits.v_max + TOL:
            out.append(f'speed {v_hi:.3f} > v_max {limits.v_max}')
        for a in (self.accel_at(0.0), self.accel_at(self.T)):
            if not limits.a_min - TOL <= a <= limits.a_max + TOL:
                out.append(f'acceleration {a:.3f} outside [{limits.a_min}, {limits.a_max}]')
        if not limits.j_min - TOL <= self.jerk <= limits.j_max + TOL:
            out.append(f'jerk {self.jerk:.3f} outside [{limits.j_min}, {limits.j_max}]')
        return out

    def feasible(self, limits: PlannerLimits) -> bool:
        return not self.violations(limits)


def release_speed(cubic: Cubic, jerk: float) -> float:
    """The highest speed after the cubic's end when its end acceleration is released at
    `jerk` (magnitude): v(T) + a(T)² / (2 j) for a(T) > 0 (speed_change's peak), else v(T).
    A jerk-limited continuation from the cubic's end cannot stay slower than this."""
    T = cubic.T
    v_end = cubic.v0 + 2 * cubic.c2 * T + 3 * cubic.c3 * T * T
    return v_end + max(cubic.accel_at(T), 0.0) ** 2 / (2 * jerk)


def line_cubic(t0: float, T: float, x0: float, v0: float, x1: float, v1: float,
               limits: PlannerLimits) -> Cubic | None:
    """A feasible cubic from (x0, v0) to x1 at t0 + T, arriving at v1 or slower, whose
    jerk-limited continuation stays within v_max; None when there is none.

    A cubic that arrives later than the earliest arrival dips and then ends accelerating:
    from (v1, a(T) > 0) every jerk-limited profile first gains a(T)² / (2 j), so at v1 near
    v_exp the plan beyond x1 would exceed v_max. The end acceleration is linear in the
    arrival speed, a(T) = (4 v1 + 2 v0) / T - 6 (x1 - x0) / T², so the arrival speed is
    lowered to the root of v + a(T)² / (2 j) = v_max where needed.
    """
    if T <= 0:
        return None
    jerk = limits.jerk
    alpha = 4.0 / T
    beta = 2.0 * v0 / T - 6.0 * (x1 - x0) / T ** 2
    if alpha * v1 + beta > 0 and v1 + (alpha * v1 + beta) ** 2 / (2 * jerk) > limits.v_max:
        # alpha²/(2j) v² + (1 + alpha beta / j) v + beta²/(2j) - v_max = 0, the larger root
        qa = alpha * alpha / (2 * jerk)
        qb = 1.0 + alpha * beta / jerk
        qc = beta * beta / (2 * jerk) - limits.v_max
        v1 = (-qb + ((qb * qb - 4 * qa * qc) ** 0.5)) / (2 * qa)
    cubic = Cubic.between(t0, T, x0, v0, x1, v1)
    if not cubic.feasible(limits) or release_speed(cubic, jerk) > limits.v_max + TOL:
        return None
    return cubic


def stop_cubic(t0: float, x0: float, v0: float, x_stop: float,
               limits: PlannerLimits) -> Cubic | None:
    """A feasible cubic that stops at x_stop, or None.

    First choice is the smooth stop, T = 3 d / v0, which also ends with zero acceleration;
    otherwise the shortest feasible duration on a grid (a creeping start from near rest).
    """
    d = x_stop - x0
    if d <= 0:
        return None
    if v0 > 0.05:
        smooth = Cubic.between(t0, 3 * d / v0, x0, v0, x_stop, 0.0)
        if smooth.feasible(limits):
            return smooth
    for T in np.geomspace(0.5, 120.0, 80):
        c = Cubic.between(t0, float(T), x0, v0, x_stop, 0.0)
        if c.feasible(limits):
            return c
    return None


def restart_cubic(t0: float, x0: float, limits: PlannerLimits) -> Cubic:
    """From rest at x0 to v_exp with zero final acceleration, within a_max and j_max.

    With v(T) = v_exp and a(T) = 0: a(0) = 2 v_exp / T and jerk = -2 v_exp / T².
    """
    v = limits.v_exp
    T = max(2 * v / limits.a_max, (2 * v / -limits.j_min) ** 0.5)
    return Cubic(t0, T, x0, 0.0, v / T, -v / (3 * T * T))
