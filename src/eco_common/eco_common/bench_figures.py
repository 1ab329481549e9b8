"""Headline figures of a benchmark, as data: what `eco-bench all` collects into its summary.

Every benchmark of the workspace prints its own detailed table and returns a list of
`Headline`s: one measured figure with its spread (median and p99 over the samples, or
mean ± std over repeats), the baseline measured in the same run where it has one, and N.
It lives in eco_common because the benchmarks live in packages that may import only it
(eco_planner_pkg, dbw_can_bridge) as well as in eco_bringup, which collects them; so does
`isolated_network`, the check of the benchmarks that start ROS processes.
"""
from __future__ import annotations

import math
import os
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

KINDS = ('median_p99', 'mean_std', 'value')


@dataclass(frozen=True)
class Stat:
    """One measured quantity over `n` samples: median and p99 (`median_p99`), mean ± std
    over repeats (`mean_std`), or one value (`value`, e.g. a count or a deterministic
    result; `n` then says what it counts)."""
    kind: str
    unit: str
    n: int
    center: float
    spread: float | None = None
    label: str = ''
    n_of: str = ''          # what n counts: 'replans', 'runs', ...
    digits: int = 2

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f'kind {self.kind!r}: one of {", ".join(KINDS)}')

    @classmethod
    def median_p99(cls, samples: Sequence[float], unit: str, *, label: str = '',
                   n_of: str = 'samples', digits: int = 2) -> Stat:
        values = sorted(float(x) for x in samples)
        if not values:
            return cls('median_p99', unit, 0, math.nan, math.nan, label, n_of, digits)
        return cls('median_p99', unit, len(values), statistics.median(values),
                   _percentile(values, 0.99), label, n_of, digits)

    @classmethod
    def mean_std(cls, samples: Sequence[float], unit: str, *, label: str = '',
                 n_of: str = 'repeats', digits: int = 2) -> Stat:
        values = [float(x) for x in samples]
        if not values:
            return cls('mean_std', unit, 0, math.nan, math.nan, label, n_of, digits)
        std = statistics.stdev(values) if len(values) > 1 else 0.0
        return cls('mean_std', unit, len(values), statistics.fmean(values), std, label, n_of,
                   digits)

    @classmethod
    def value(cls, value: float, unit: str, *, n: int = 1, label: str = '',
              n_of: str = 'run', digits: int = 2) -> Stat:
        return cls('value', unit, n, float(value), None, label, n_of, digits)

    def text(self) -> str:
        unit = f' {self.unit}' if self.unit else ''
        d = self.digits
        if self.kind == 'median_p99':
            body = f'median {self.center:.{d}f}, p99 {self.spread:.{d}f}{unit}'
        elif self.kind == 'mean_std' and self.n > 1:
            body = f'{self.center:.{d}f} ± {self.spread:.{d}f}{unit}'
        else:  # one value, or one repeat (no spread)
            body = f'{self.center:.{d}f}{unit}'
        return f'{self.label}: {body}' if self.label else body

    def n_text(self) -> str:
        # n_of is written in the plural ('repeats of 2000 calls'); one of them reads singular
        what = self.n_of
        if self.n == 1:
            first, _, rest = what.partition(' ')
            what = ' '.join(filter(None, (first.removesuffix('s'), rest)))
        return f'{self.n} {what}'.strip()


@dataclass(frozen=True)
class Headline:
    """One row of the summary: a benchmark's figure and, where it has one, its baseline
    from the same run."""
    benchmark: str
    figure: str
    value: Stat
    baseline: Stat | None = None
    note: str = ''


def headline_to_dict(row: Headline) -> dict:
    return asdict(row)


def headline_from_dict(data: dict) -> Headline:
    """The inverse of `headline_to_dict` (what a benchmark process hands its collector)."""
    base = data.get('baseline')
    return Headline(data['benchmark'], data['figure'], Stat(**data['value']),
                    Stat(**base) if base else None, data.get('note', ''))


def isolated_network() -> bool:
    """Inside tools/netns-run (ECO_NETNS=1): DDS and CAN over UDP multicast stay on this
    namespace's loopback, so a benchmark may start ROS processes."""
    return os.environ.get('ECO_NETNS') == '1'


def _percentile(sorted_values: list[float], q: float) -> float:
    """Linear interpolation between closest ranks (numpy's default)."""
    if len(sorted_values) == 1:
        return sorted_values[0]
    pos = q * (len(sorted_values) - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, len(sorted_values) - 1)
    return sorted_values[lo] + (sorted_values[hi] - sorted_values[lo]) * (pos - lo)


def summary_table(rows: Sequence[Headline], not_run: Mapping[str, str] | None = None) -> str:
    """The one summary table: benchmark, figure, value with spread, baseline, N; then a
    row for each benchmark in `not_run` (name -> why: failed, skipped)."""
    lines = ['| benchmark | figure | value (spread) | baseline, same run | N |',
             '|---|---|---|---|---|']
    for r in rows:
        value = r.value.text() + (f' ({r.note})' if r.note else '')
        baseline = r.baseline.text() if r.baseline else '—'
        n = r.value.n_text()
        if r.baseline and r.baseline.n_text() != n:
            n += f'; baseline {r.baseline.n_text()}'
        lines.append(f'| {r.benchmark} | {r.figure} | {value} | {baseline} | {n} |')
    for name, why in (not_run or {}).items():
        lines.append(f'| {name} | not run | {why} | | |')
    return '\n'.join(lines)
