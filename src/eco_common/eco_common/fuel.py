"""Fuel model and utility of METHOD.md, shared by the optimization planner and the evaluator.

    e(v, a) = alpha + beta v + gamma v² + theta v a + eta a²      (fuel rate)
    U(J)    = w1 · (−T_pass) + w2 · (−E(J))

The regression coefficients are those of Shi et al. (2022). Negative accelerations are
not clipped: the model is the paper's quadratic, used as written.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FuelModel:
    alpha: float = 0.15
    beta: float = 0.0025
    gamma: float = 0.00006
    theta: float = 0.00035
    eta: float = 0.0004

    def rate(self, v, a):
        """Fuel rate e(v, a) (model units per second), elementwise."""
        v = np.asarray(v, dtype=float)
        a = np.asarray(a, dtype=float)
        return (self.alpha + self.beta * v + self.gamma * v * v
                + self.theta * v * a + self.eta * a * a)

    def energy(self, t, v, a) -> float:
        """E = ∫ e(v, a) dt by the trapezoidal rule over the samples."""
        t = np.asarray(t, dtype=float)
        if len(t) < 2:
            return 0.0
        r = self.rate(v, a)
        return float(np.sum(0.5 * (r[1:] + r[:-1]) * np.diff(t)))

    def as_dict(self) -> dict:
        return dict(alpha=self.alpha, beta=self.beta, gamma=self.gamma,
                    theta=self.theta, eta=self.eta)


@dataclass(frozen=True)
class UtilityWeights:
    w_time: float = 1.0   # w1, per second of T_pass
    w_fuel: float = 1.0   # w2, per unit of fuel

    def utility(self, duration: float, energy: float) -> float:
        return -self.w_time * duration - self.w_fuel * energy

    def as_dict(self) -> dict:
        return dict(w1=self.w_time, w2=self.w_fuel)
