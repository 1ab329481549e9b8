"""eco-bench: the one front door to every benchmark of the workspace.

    eco-bench --list                      # the benchmarks, one a line
    eco-bench NAME [--quick] [its options]   # one benchmark; NAME --help for its options
    eco-bench all [--quick] [--skip NAME ...]
    tools/netns-run eco-bench all         # = make bench (the recorder and the bridge
                                          #   latency start DDS processes)

Each benchmark prints its own detailed table and returns its headline figures
(`eco_common.bench_figures.Headline`). `all` runs every benchmark in turn, each in a fresh
process (no benchmark inherits another's imports, caches or solvers), at its documented
size (the benchmark's own defaults; `--quick`: a small size that only shows the benchmark
still runs, for tests), and ends with one summary table: one row per headline figure, its
spread, the baseline from the same run, and N. The registry is `BENCHMARKS`: a
benchmark's module, its argument function and its run function, imported only when that
benchmark runs.
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from eco_common.bench_figures import (
    Headline,
    headline_from_dict,
    headline_to_dict,
    isolated_network,
    summary_table,
)


@dataclass(frozen=True)
class Benchmark:
    name: str
    help: str
    module: str
    add_arguments: str          # function(parser) -> parser: the benchmark's own options
    run: str                    # function(namespace) -> list[Headline]
    quick: tuple[str, ...] = ()  # its options under --quick (explicit options still win)
    needs_netns: bool = False   # starts DDS processes: only inside tools/netns-run

    def functions(self) -> tuple[Callable, Callable]:
        module = importlib.import_module(self.module)
        return getattr(module, self.add_arguments), getattr(module, self.run)


RECORDER_EVALUATOR = 'eco_bringup.benchmarks.recorder_evaluator'
BENCHMARKS = (
    Benchmark('planner', 'planner replan time per plugin vs the seed-style baseline '
              '(../shared/anchors/seed_style_planner.py), QP fuel vs a tight IPOPT solve',
              'eco_planner_pkg.bench', 'add_arguments', 'run_planner_bench',
              quick=('--seed-every', '40', '--fuel-every', '100', '--no-ipopt',
                     '--paced-states', '40')),
    Benchmark('recorder', 'eval_recorder_node at 5,000 Odometry msg/s vs a deserialize + '
              're-encode recorder (tools/netns-run)', RECORDER_EVALUATOR,
              'add_recorder_arguments', 'run_recorder',
              quick=('--seconds', '2', '--variants', 'raw', 'baseline'), needs_netns=True),
    Benchmark('eval', 'eco-eval on a synthetic 60 s run vs rclpy-decoding evaluation',
              RECORDER_EVALUATOR, 'add_eval_arguments', 'run_eval',
              quick=('--seconds', '10', '--repeats', '1')),
    Benchmark('tracker', 'tracker closed loop on scenario-1 plans vs a textbook speed-P loop '
              '(simulated time)', 'eco_bringup.tracker_bench', 'add_arguments', 'run_bench',
              quick=('--no-rolling',)),
    Benchmark('lockstep', 'wall time of one lockstep run vs real time',
              'eco_bringup.sim.lockstep_bench', 'add_arguments', 'run_bench',
              quick=('--repeats', '1', '--planners', 'analytical')),
    Benchmark('dbw', 'DBW codec vs bare cantools, ECU tick, report period, bridge latency '
              '(the latency part inside tools/netns-run)', 'dbw_can_bridge.bench',
              'add_arguments', 'run_bench',
              quick=('--calls', '2000', '--repeats', '2', '--period-seconds', '1')),
)
BY_NAME = {b.name: b for b in BENCHMARKS}


def benchmark_list() -> str:
    width = max(len(b.name) for b in BENCHMARKS)
    return '\n'.join([f'{b.name:{width}}  {b.help}' for b in BENCHMARKS]
                     + [f'{"all":{width}}  every benchmark in turn, then one summary table'])


USAGE = ('usage: eco-bench --list | eco-bench NAME [--quick] [its options] | '
         'eco-bench all [--quick] [--skip NAME ...]')


def all_parser() -> argparse.ArgumentParser:
    every = argparse.ArgumentParser(prog='eco-bench all', description='Every benchmark in '
                                    'turn, each in a fresh process, then one summary table.')
    every.add_argument('--quick', action='store_true',
                       help='each benchmark at its quick size (a test that it still runs)')
    every.add_argument('--skip', nargs='+', default=[], choices=list(BY_NAME), metavar='NAME',
                       help='benchmarks to leave out')
    return every


def parse_benchmark_args(bench: Benchmark, argv: list[str]) -> argparse.Namespace:
    """The benchmark's own options, plus --quick: its quick size, under the options given."""
    add_arguments, _run = bench.functions()
    parser = add_arguments(argparse.ArgumentParser(prog=f'eco-bench {bench.name}',
                                                   description=bench.help))
    parser.add_argument('--quick', action='store_true',
                        help=f'quick size: {shlex.join(bench.quick) or "its defaults"}')
    ns = parser.parse_args(argv)
    return parser.parse_args([*bench.quick, *argv]) if ns.quick else ns


def run_one(bench: Benchmark, argv: list[str]) -> list[Headline]:
    _add_arguments, run = bench.functions()
    return list(run(parse_benchmark_args(bench, argv)))


def _one_process(bench: Benchmark, argv: list[str]) -> tuple[list[Headline], str]:
    """Run a benchmark in a fresh process; its headlines and '' or why it failed."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'headlines.json'
        done = subprocess.run([sys.executable, '-m', 'eco_bringup.benchmarks.cli',
                               '--headlines-out', str(out), bench.name, *argv])
        if done.returncode != 0 or not out.exists():
            return [], f'failed (exit {done.returncode})'
        return [headline_from_dict(d) for d in json.loads(out.read_text())], ''


def run_all(quick: bool, skip: list[str]) -> int:
    rows: list[Headline] = []
    not_run: dict[str, str] = {}
    took: list[str] = []
    started = time.monotonic()
    for bench in BENCHMARKS:
        if bench.name in skip:
            not_run[bench.name] = 'skipped (--skip)'
            continue
        if bench.needs_netns and not isolated_network():
            not_run[bench.name] = 'skipped: starts DDS processes, run inside tools/netns-run'
            continue
        argv = ['--quick'] if quick else []
        print(f'\n## eco-bench {shlex.join([bench.name, *argv])}\n', flush=True)
        t0 = time.monotonic()
        got, why = _one_process(bench, argv)
        took.append(f'{bench.name} {time.monotonic() - t0:.0f} s')
        rows += got
        if why:
            not_run[bench.name] = why
    total = time.monotonic() - started
    size = 'quick sizes (--quick): not figures to quote' if quick else 'documented sizes'
    print(f'\n## eco-bench all: summary ({size}; {os.cpu_count()} CPUs, load average '
          f'{os.getloadavg()[0]:.1f} at the end)\n')
    print(summary_table(rows, not_run))
    print(f'\ntime: {", ".join(took)}; total {total:.0f} s')
    return 1 if any(why.startswith('failed') for why in not_run.values()) else 0


def main(args=None) -> int:
    argv = list(sys.argv[1:] if args is None else args)
    headlines_out = None
    if argv[:1] == ['--headlines-out'] and len(argv) > 1:
        # internal: a benchmark process of `all` hands its headlines to its parent here
        headlines_out, argv = argv[1], argv[2:]
    if not argv or argv[0] in ('-h', '--help'):
        print(f'{USAGE}\n\nbenchmarks:\n{benchmark_list()}', file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name == '--list':
        print(benchmark_list())
        return 0
    if name == 'all':
        ns = all_parser().parse_args(rest)
        return run_all(ns.quick, ns.skip)
    bench = BY_NAME.get(name)
    if bench is None:
        print(f'eco-bench: unknown benchmark {name!r}; available: '
              f'{", ".join([*BY_NAME, "all"])} (eco-bench --list)', file=sys.stderr)
        return 2
    if bench.needs_netns and not isolated_network() and not {'-h', '--help'} & set(rest):
        print(f'eco-bench {bench.name}: it starts DDS processes; run it as '
              f'tools/netns-run eco-bench {bench.name}', file=sys.stderr)
        return 2
    rows = run_one(bench, rest)
    if headlines_out:
        Path(headlines_out).write_text(json.dumps([headline_to_dict(r) for r in rows]))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
