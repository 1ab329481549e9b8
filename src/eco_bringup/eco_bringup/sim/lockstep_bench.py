"""Wall time of lockstep runs beside their baseline: the same test in real time.

    python -m eco_bringup.sim.lockstep_bench [--repeats 3] [--planners optimization analytical]
                                             [--campaign-runs 10000 --cores 64]

A full-graph run takes its test time in wall time (plus start-up), so the simulated test
time of each run is the baseline. The split (planner calls, from the planner's own solve
times, vs the rest of the 10 ms loop per tick, and the evaluation) shows where the time
goes. Runs per core-second and a campaign projection follow from the median wall time:
runs / (cores × runs per core-second), assuming one run per core at a time, no start-up
or data-transfer cost (a lockstep row is < 1 kB), and a cluster core as fast as this one
at this load average.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

from eco_bringup.sim.lockstep import PHYSICS_DT_S, LockstepConfig, run_lockstep, to_run_data


def measure(planner: str, red_extension: float, repeats: int) -> dict:
    card = {'planner': {'plugin': planner},
            'scenario': {'red_extension': {'seconds': red_extension}}}
    walls, sims, solves, evals, n_plans = [], [], [], [], 0
    for _ in range(repeats):
        r = run_lockstep(LockstepConfig.from_card(card), evaluate=False)
        t = time.perf_counter()
        from eval_recorder.evaluate import EvalOptions, evaluate_run
        evaluate_run(to_run_data(r), EvalOptions())
        evals.append(time.perf_counter() - t)
        walls.append(r.wall_time_s + evals[-1])
        sims.append(r.sim_time_s)
        solves.append(sum(float(st['solve_ms']) for _t, st in r.planner_status) / 1e3)
        n_plans = len(r.plans)
    wall, sim = statistics.median(walls), statistics.median(sims)
    solve, ev = statistics.median(solves), statistics.median(evals)
    ticks = sim / PHYSICS_DT_S
    return {'planner': planner, 'sim': sim, 'wall': wall, 'min': min(walls),
            'max': max(walls), 'solve': solve, 'eval': ev,
            'tick_ms': (wall - solve - ev) / ticks * 1e3, 'plans': n_plans}


def main(args=None) -> int:
    p = argparse.ArgumentParser(prog='python -m eco_bringup.sim.lockstep_bench')
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--planners', nargs='+', default=['optimization', 'analytical'])
    p.add_argument('--red-extension', type=float, default=0.0)
    p.add_argument('--campaign-runs', type=int, default=10000)
    p.add_argument('--cores', type=int, default=64)
    opts = p.parse_args(args)
    load = os.getloadavg()[0]
    print(f'host: {os.cpu_count()} CPUs, load average {load:.2f} at start; '
          f'{opts.repeats} runs per planner (median, min-max)')
    print('| planner | test time (s) | wall time (s) | speed-up vs real time | planner calls (s) '
          '| rest of the loop per 10 ms tick (ms) | evaluation (s) | plans | runs per '
          f'core-second | {opts.campaign_runs} runs on {opts.cores} cores |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for planner in opts.planners:
        m = measure(planner, opts.red_extension, opts.repeats)
        rate = 1.0 / m['wall']
        hours = opts.campaign_runs / (opts.cores * rate) / 3600
        print(f"| {planner} | {m['sim']:.2f} | {m['wall']:.2f} ({m['min']:.2f}-{m['max']:.2f}) "
              f"| {m['sim'] / m['wall']:.1f}× | {m['solve']:.2f} | {m['tick_ms']:.3f} "
              f"| {m['eval']:.2f} | {m['plans']} | {rate:.3f} | {hours * 60:.1f} min |")
    print(f'load average {os.getloadavg()[0]:.2f} at the end')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
