"""Wall time of lockstep runs beside their baseline: the same test in real time.

    eco-bench lockstep [--repeats 3] [--planners optimization analytical]
                       [--campaign-runs 10000 --cores 64] [--baseline-tree DIR]
    python -m eco_bringup.sim.lockstep_bench [the same options]

With --baseline-tree (another checkout of this workspace, e.g. `git worktree add /tmp/base
<commit>`), every repeat runs in two fresh processes, one on that tree's sources and one on
this one's, alternating, so both see the same host load; the table then has a row per tree
and says whether the runs' results (indicator, crossing, plan count, RMSE) are identical.
Each process makes one cold run (imports done, caches empty) and one steady-state run, the
one a sweep worker makes after its first; the speed-up is the steady-state one.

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
import inspect
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from eco_common.bench_figures import Headline, Stat

from eco_bringup.sim.lockstep import PHYSICS_DT_S


def measured_run(planner: str, red_extension: float, card_path: str = '') -> dict:
    """One timed lockstep run of the default card (or the card at `card_path`) and its
    evaluation. Its source also runs as is in a fresh interpreter on a baseline tree
    (`--baseline-tree`, default card only), so it imports and calls only what both trees
    have."""
    from eco_eval.evaluate import EvalOptions, evaluate_run

    from eco_bringup.sim.lockstep import LockstepConfig, run_lockstep, to_run_data
    if card_path:
        import yaml
        with open(card_path) as fh:
            card = yaml.safe_load(fh)
        card['planner'] = {**(card.get('planner') or {}), 'plugin': planner}
    else:
        card = {'planner': {'plugin': planner},
                'scenario': {'red_extension': {'seconds': red_extension}}}
    r = run_lockstep(LockstepConfig.from_card(card), evaluate=False)
    started = time.perf_counter()
    report = evaluate_run(to_run_data(r), EvalOptions())
    evaluation = time.perf_counter() - started
    return {'wall': r.wall_time_s + evaluation, 'eval': evaluation, 'sim': r.sim_time_s,
            'solve': sum(float(st['solve_ms']) for _t, st in r.planner_status) / 1e3,
            'plans': len(r.plans),
            'result': [report.indicators[0].value if report.indicators else None,
                       r.crossing.t if r.crossing else None, len(r.plans),
                       report.tracking.rmse_s]}


def measure(planner: str, red_extension: float, repeats: int, card_path: str = '') -> dict:
    runs = [measured_run(planner, red_extension, card_path) for _ in range(repeats)]
    walls = [r['wall'] for r in runs]
    wall, sim = statistics.median(walls), statistics.median(r['sim'] for r in runs)
    solve = statistics.median(r['solve'] for r in runs)
    ev = statistics.median(r['eval'] for r in runs)
    ticks = sim / PHYSICS_DT_S
    return {'planner': planner, 'sim': sim, 'wall': wall, 'min': min(walls),
            'max': max(walls), 'walls': walls, 'solve': solve, 'eval': ev,
            'tick_ms': (wall - solve - ev) / ticks * 1e3, 'plans': runs[-1]['plans']}


# A fresh interpreter on either tree: measured_run's own source, a cold run, then the
# steady-state run a sweep worker makes from its second job on.
_WORKER = 'import time\n' + inspect.getsource(measured_run) + '''
import json, sys
import eco_bringup
planner, extension = sys.argv[1], float(sys.argv[2])
cold = measured_run(planner, extension)
warm = measured_run(planner, extension)
print(json.dumps({'source': eco_bringup.__file__, 'cold': cold, 'warm': warm}))
'''

PACKAGES = ('eco_common', 'spat_sim', 'dbw_can_bridge', 'eco_planner_pkg', 'eco_control_pkg',
            'eco_bag', 'eval_recorder', 'eco_eval', 'v2x_bridge', 'eco_bringup')


def _run_worker(tree: Path | None, planner: str, extension: float) -> dict:
    env = dict(os.environ)
    if tree is not None:
        paths = [str(tree / 'src' / pkg) for pkg in PACKAGES if (tree / 'src' / pkg).is_dir()]
        env['PYTHONPATH'] = os.pathsep.join(paths + [env.get('PYTHONPATH', '')])
        # its own config files too: without this tree's install on the ament index, each
        # package finds its config/ in that tree's sources (node_params.config_path); with
        # it, a baseline was given this tree's parameter files, and refused a new parameter
        env['AMENT_PREFIX_PATH'] = str(tree)   # a prefix with no ament index in it
    done = subprocess.run([sys.executable, '-c', _WORKER, planner, str(extension)], env=env,
                          capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise SystemExit(f'lockstep_bench: the worker on {tree or "this tree"} failed: '
                         f'{done.stderr.strip().splitlines()[-1:]}')
    return json.loads(done.stdout.strip().splitlines()[-1])


def compare_trees(baseline: Path, planner: str, extension: float, repeats: int) -> dict:
    """{'baseline': [...], 'current': [...]} worker results, alternating per repeat."""
    out: dict[str, list[dict]] = {'baseline': [], 'current': []}
    for _ in range(repeats):
        out['baseline'].append(_run_worker(baseline, planner, extension))
        out['current'].append(_run_worker(None, planner, extension))
    return out


def _tree_rows(planner: str, results: dict) -> list[str]:
    lines = []
    for tree, runs in results.items():
        warm = [r['warm']['wall'] for r in runs]
        cold = [r['cold']['wall'] for r in runs]
        solve = statistics.median(r['warm']['solve'] for r in runs)
        sim = runs[0]['warm']['sim']
        wall = statistics.median(warm)
        ticks = sim / PHYSICS_DT_S
        lines.append(f"| {planner} | {tree} | {sim:.2f} | {wall:.2f} ({min(warm):.2f}-"
                     f"{max(warm):.2f}) | {sim / wall:.1f}× ({sim / max(warm):.1f}-"
                     f"{sim / min(warm):.1f}) | {statistics.median(cold):.2f} | {solve:.2f} | "
                     f"{(wall - solve) / ticks * 1e3:.3f} |")
    same = all(r['warm']['result'] == r['cold']['result'] == results['baseline'][0]['warm'][
        'result'] for runs in results.values() for r in runs)
    lines.append(f"| {planner} | results | identical in every run: **{'yes' if same else 'NO'}**"
                 f" | | | | | |")
    return lines


def _headline(planner: str, walls: list[float], sim: float, what: str,
              baseline: list[float] | None = None) -> Headline:
    wall = Stat.mean_std(walls, 's', n_of=what)
    base = (Stat.mean_std(baseline, 's', label='baseline tree', n_of=what) if baseline
            else Stat.value(sim, 's', label='real time (the test time)'))
    return Headline('lockstep', f'one run, {planner} planner: wall', wall, base,
                    note=f'{sim / wall.center:.1f}× real time')


def _checkout(value: str) -> Path:
    """--baseline-tree: another checkout of this workspace (checked at parse time, so both
    entry points, eco-bench and python -m, refuse a wrong path with the same message)."""
    tree = Path(value)
    if not (tree / 'src' / 'eco_bringup').is_dir():
        raise argparse.ArgumentTypeError(f'{tree}: no src/eco_bringup there')
    return tree


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--planners', nargs='+', default=['optimization', 'analytical'])
    p.add_argument('--red-extension', type=float, default=0.0)
    p.add_argument('--campaign-runs', type=int, default=10000)
    p.add_argument('--cores', type=int, default=64)
    p.add_argument('--baseline-tree', type=_checkout, default=None,
                   help='another checkout to measure beside this one, alternating')
    p.add_argument('--scenarios', nargs='+', default=['default'], metavar='CARD',
                   help="shipped cards to measure, each beside the others in the same run "
                        "(e.g. default sumo-actuated); default: the default card")
    return p


def main(args=None) -> int:
    p = add_arguments(argparse.ArgumentParser(prog='python -m eco_bringup.sim.lockstep_bench'))
    run_bench(p.parse_args(args))
    return 0


def run_bench(opts) -> list[Headline]:
    """Prints the table; returns each planner's wall time per run beside real time (or, with
    --baseline-tree, beside the baseline tree's steady-state runs)."""
    out = []
    load = os.getloadavg()[0]
    if opts.baseline_tree is not None:
        print(f'host: {os.cpu_count()} CPUs, load average {load:.2f} at start; {opts.repeats} '
              'pairs of fresh processes per planner (baseline, this tree, alternating); '
              'steady-state run: median (min-max)')
        print('| planner | tree | test time (s) | wall time (s) | × real time | cold first run '
              '(s) | planner calls (s) | rest per 10 ms tick incl. evaluation (ms) |')
        print('|---|---|---|---|---|---|---|---|')
        for planner in opts.planners:
            results = compare_trees(opts.baseline_tree.resolve(), planner, opts.red_extension,
                                    opts.repeats)
            sources = {tree: {r['source'] for r in runs} for tree, runs in results.items()}
            for line in _tree_rows(planner, results):
                print(line, flush=True)
            if sources['baseline'] & sources['current']:
                raise SystemExit('lockstep_bench: the baseline ran this tree\'s sources')
            out.append(_headline(planner, [r['warm']['wall'] for r in results['current']],
                                 results['current'][0]['warm']['sim'], 'steady-state runs',
                                 [r['warm']['wall'] for r in results['baseline']]))
        print(f'load average {os.getloadavg()[0]:.2f} at the end')
        return out
    print(f'host: {os.cpu_count()} CPUs, load average {load:.2f} at start; '
          f'{opts.repeats} runs per planner and scenario (median, min-max)')
    print('| scenario | planner | test time (s) | wall time (s) | speed-up vs real time | '
          'planner calls (s) | rest of the loop per 10 ms tick (ms) | evaluation (s) | plans '
          f'| runs per core-second | {opts.campaign_runs} runs on {opts.cores} cores |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    from eco_bringup.sim.sweep_cli import shipped_card
    for scenario in opts.scenarios:
        path = '' if scenario == 'default' else shipped_card(scenario)
        for planner in opts.planners:
            m = measure(planner, opts.red_extension, opts.repeats, path)
            rate = 1.0 / m['wall']
            hours = opts.campaign_runs / (opts.cores * rate) / 3600
            print(f"| {scenario} | {planner} | {m['sim']:.2f} | {m['wall']:.2f} "
                  f"({m['min']:.2f}-{m['max']:.2f}) | {m['sim'] / m['wall']:.1f}× "
                  f"| {m['solve']:.2f} | {m['tick_ms']:.3f} | {m['eval']:.2f} | {m['plans']} "
                  f"| {rate:.3f} | {hours * 60:.1f} min |", flush=True)
            out.append(_headline(planner if scenario == 'default' else
                                 f'{planner} ({scenario})', m['walls'], m['sim'],
                                 'runs (the first one cold)'))
    print(f'load average {os.getloadavg()[0]:.2f} at the end')
    return out


if __name__ == '__main__':
    raise SystemExit(main())
