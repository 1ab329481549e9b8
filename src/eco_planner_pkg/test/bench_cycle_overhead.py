"""The planner cycle around the plugin: PlannerCycle.step (signal view, start state, the plan
contract, the report) against plugin.plan alone, in the same run, 300 calls per planner.

    python src/eco_planner_pkg/test/bench_cycle_overhead.py   (figures: docs/BENCHMARKS.md)
"""
from __future__ import annotations

import statistics
import time

from eco_planner_pkg.cycle import make_planner_cycle
from eco_planner_pkg.scenarios import reference_spat

CALLS = 300


def _figures(seconds: list[float]) -> str:
    ordered = sorted(seconds)
    return (f'median {statistics.median(ordered) * 1e3:.3f} ms, '
            f'p99 {ordered[int(0.99 * len(ordered))] * 1e3:.3f} ms')


def main() -> None:
    for name in ('optimization', 'analytical'):
        cycle = make_planner_cycle({'planner': name, 'continuity.enabled': False})
        now = 100.0
        cycle.on_spat(reference_spat(t0=now, stamp=now), now)
        cycle.on_odom(0.0, 5.0, now, now)
        bare, whole = [], []
        for _ in range(CALLS):
            call = cycle.begin(now)
            t0 = time.perf_counter()
            cycle.plugin.plan(call.state, call.view, now)
            bare.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            result = cycle.step(now)
            whole.append(time.perf_counter() - t0)
            assert not result.report.fallback, result.report.status
        print(f'{name}: plugin.plan alone {_figures(bare)} | PlannerCycle.step (contract + '
              f'report) {_figures(whole)}')


if __name__ == '__main__':
    main()
