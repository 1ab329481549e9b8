"""Uncertainty of repeated runs: mean, spread and a 95 % bootstrap interval (METHOD.md).

One method for every table (sweep cells, campaign cells, planner differences):

- spread: the sample standard deviation (n − 1);
- 95 % CI of the mean: percentile bootstrap, B = BOOTSTRAP_SAMPLES resamples drawn with a
  fixed seed (BOOTSTRAP_SEED), so a table is repeatable to the last digit;
- a difference between two planners is paired by seed when both have the same seeds
  (the same disturbance and V2X draws), the CI is that of the mean paired difference;
- a value is *resolved* against a compared value (1 for R and G, 0 for a difference) when
  its interval excludes it, else **unresolved**.
Fewer than two finite values give no interval (n = 1 is one run, not a distribution), and
below MIN_RESOLVE_N values nothing is called resolved: a percentile bootstrap of 2-4 values
gives intervals much too narrow (it can only resample what it saw).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BOOTSTRAP_SAMPLES = 2000
BOOTSTRAP_SEED = 20240611
CONFIDENCE = 0.95
MIN_RESOLVE_N = 5


@dataclass(frozen=True)
class Summary:
    n: int
    mean: float | None
    std: float | None
    ci_low: float | None
    ci_high: float | None

    def straddles(self, value: float) -> bool:
        """Whether the interval contains `value` (no interval, or fewer than MIN_RESOLVE_N
        values: unresolved too)."""
        if self.ci_low is None or self.ci_high is None or self.n < MIN_RESOLVE_N:
            return True
        return self.ci_low <= value <= self.ci_high

    def columns(self, name: str) -> dict:
        """Flat columns for rows and files: NAME_mean, NAME_std, NAME_ci_low, NAME_ci_high."""
        return {f'{name}_mean': self.mean, f'{name}_std': self.std,
                f'{name}_ci_low': self.ci_low, f'{name}_ci_high': self.ci_high}

    def text(self, digits: int = 4) -> str:
        """'mean ± std [low, high]', '–' without values."""
        if self.mean is None:
            return '–'
        if self.ci_low is None:
            return f'{self.mean:.{digits}f} (n = 1)'
        return (f'{self.mean:.{digits}f} ± {self.std:.{digits}f} '
                f'[{self.ci_low:.{digits}f}, {self.ci_high:.{digits}f}]')


def _finite(values) -> np.ndarray:
    xs = np.asarray([v for v in values if v is not None], dtype=float)
    return xs[np.isfinite(xs)]


def summarize(values) -> Summary:
    """Mean, std (n − 1) and the 95 % percentile-bootstrap CI of the mean."""
    xs = _finite(values)
    if len(xs) == 0:
        return Summary(0, None, None, None, None)
    mean = float(xs.mean())
    if len(xs) == 1:
        return Summary(1, mean, None, None, None)
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    means = xs[rng.integers(0, len(xs), size=(BOOTSTRAP_SAMPLES, len(xs)))].mean(axis=1)
    tail = 100 * (1 - CONFIDENCE) / 2
    low, high = np.percentile(means, [tail, 100 - tail])
    return Summary(len(xs), mean, float(xs.std(ddof=1)), float(low), float(high))


def difference(a: dict[int, float | None], b: dict[int, float | None]) -> tuple[Summary, str]:
    """a − b of two planners' values by seed: paired when the seeds are the same, else the
    difference of independent bootstrap means. Returns (summary, 'paired'|'unpaired')."""
    common = sorted(k for k in set(a) & set(b) if a[k] is not None and b[k] is not None)
    if common and len(common) == len(a) == len(b):
        return summarize([a[k] - b[k] for k in common]), 'paired'
    xa, xb = _finite(a.values()), _finite(b.values())
    if len(xa) < 2 or len(xb) < 2:
        mean = float(xa.mean() - xb.mean()) if len(xa) and len(xb) else None
        return Summary(min(len(xa), len(xb)), mean, None, None, None), 'unpaired'
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    ma = xa[rng.integers(0, len(xa), size=(BOOTSTRAP_SAMPLES, len(xa)))].mean(axis=1)
    mb = xb[rng.integers(0, len(xb), size=(BOOTSTRAP_SAMPLES, len(xb)))].mean(axis=1)
    tail = 100 * (1 - CONFIDENCE) / 2
    low, high = np.percentile(ma - mb, [tail, 100 - tail])
    std = math.sqrt(xa.var(ddof=1) / len(xa) + xb.var(ddof=1) / len(xb)) * math.sqrt(
        min(len(xa), len(xb)))
    return Summary(min(len(xa), len(xb)), float(xa.mean() - xb.mean()), std, float(low),
                   float(high)), 'unpaired'


def verdict(summary: Summary, compared: float) -> str:
    """'resolved' when the interval excludes `compared`, 'unresolved' when it contains it,
    'n < 5' with fewer values than MIN_RESOLVE_N (no interval of so few says either)."""
    if summary.n < MIN_RESOLVE_N:
        return f'n < {MIN_RESOLVE_N}'
    return 'unresolved' if summary.straddles(compared) else 'resolved'
