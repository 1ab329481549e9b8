"""Wall time of lockstep runs beside their baseline: the same test in real time.

    python -m eval_recorder.lockstep_bench [--repeats 3] [--planners optimization analytical]

A full-graph run takes its test time in wall time (plus start-up), so the simulated test
time of each run is the baseline. The split (planner calls vs the rest of the loop) shows
where the time goes.
"""
from __future__ import annotations

import argparse
import os
import statistics

from eval_recorder.lockstep import LockstepConfig, run_lockstep


def main(args=None) -> int:
    p = argparse.ArgumentParser(prog='python -m eval_recorder.lockstep_bench')
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--planners', nargs='+', default=['optimization', 'analytical'])
    p.add_argument('--red-extension', type=float, default=0.0)
    opts = p.parse_args(args)
    load = os.getloadavg()[0]
    print(f'host: {os.cpu_count()} CPUs, load average {load:.2f} at start')
    print('| planner | test time (s) | wall time (s), median of runs | speed-up vs real time '
          '| planner calls (s) | plans |')
    print('|---|---|---|---|---|---|')
    for planner in opts.planners:
        card = {'planner': {'plugin': planner},
                'scenario': {'red_extension': {'seconds': opts.red_extension}}}
        walls, sims, solves, n_plans = [], [], [], 0
        for _ in range(opts.repeats):
            r = run_lockstep(LockstepConfig.from_card(card))
            walls.append(r.wall_time_s)
            sims.append(r.sim_time_s)
            solves.append(sum(float(st['solve_ms']) for _t, st in r.planner_status) / 1e3)
            n_plans = len(r.plans)
        wall = statistics.median(walls)
        sim = statistics.median(sims)
        print(f'| {planner} | {sim:.2f} | {wall:.2f} (min {min(walls):.2f}, max '
              f'{max(walls):.2f}) | {sim / wall:.1f}× | {statistics.median(solves):.2f} '
              f'| {n_plans} |')
    print(f'load average {os.getloadavg()[0]:.2f} at the end')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
