"""eco-sweep: Monte-Carlo sweep of lockstep runs over seeds and a grid of one parameter.

    eco-sweep --planners optimization analytical --red-extension 0 2 4 6 --seeds 20
    eco-sweep --delay 0 0.1 0.2 0.3 --seeds 10 --out runs/sweep-delay

Writes sweep.json, sweep.md, sweep.csv and sweep_indicators.png to --out. Each run is a
lockstep simulation (eval_recorder.lockstep) of the card (--card, default: the default
card) with the planner, the grid value and the seed set; rows depend only on that, so a
sweep is repeatable whatever the worker count. Exit 0 when every run was evaluated, 1 when
some were not (their rows say why), 2 on bad options.
"""
from __future__ import annotations

import argparse
import multiprocessing
import sys
import time
from pathlib import Path

import yaml

from eval_recorder import sweep as S
from eval_recorder.lockstep_card import CardSectionError, load_card_file, resolve_card, set_path

# Named grids: option -> (card path, label). --grid PATH V... covers any other card key.
NAMED_GRIDS = {
    'red_extension': ('scenario.red_extension.seconds', 'red extension (s)'),
    'delay': ('vehicle.disturbance.actuator_delay_s', 'actuator delay (s)'),
    'v2x_latency': ('scenario.v2x.latency_s', 'V2X latency (s)'),
    'v2x_loss': ('scenario.v2x.loss', 'V2X loss'),
    'speed_noise': ('vehicle.disturbance.speed_noise', 'speed noise (m/s)'),
}


def _override(text: str) -> tuple[str, object]:
    if '=' not in text:
        raise argparse.ArgumentTypeError(f'{text!r}: an override is key.path=value')
    key, value = text.split('=', 1)
    return key.strip(), yaml.safe_load(value)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='eco-sweep', description=__doc__.split('\n')[0])
    p.add_argument('--card', help='base test card (eco_bringup YAML); default: the default card')
    p.add_argument('--set', dest='overrides', type=_override, action='append', default=[],
                   metavar='KEY=VALUE', help='card override, e.g. scenario.v2x.loss=0.1')
    p.add_argument('--planners', nargs='+', default=['optimization', 'analytical'],
                   help='planner plugins (default: optimization analytical)')
    p.add_argument('--red-extension', nargs='+', type=float, metavar='S')
    p.add_argument('--delay', nargs='+', type=float, metavar='S',
                   help='extra actuator dead time (vehicle.disturbance.actuator_delay_s)')
    p.add_argument('--v2x-latency', nargs='+', type=float, metavar='S')
    p.add_argument('--v2x-loss', nargs='+', type=float, metavar='P')
    p.add_argument('--speed-noise', nargs='+', type=float, metavar='STD')
    p.add_argument('--grid', nargs='+', metavar=('PATH', 'VALUE'),
                   help='any card path and its values, e.g. --grid scenario.v2x.noise_s 0 0.5 1')
    p.add_argument('--seeds', type=int, default=10, help='runs per cell (default 10)')
    p.add_argument('--seed-base', type=int, default=1, help='first seed (default 1)')
    p.add_argument('--disturbance', choices=sorted(S.DISTURBANCE_PRESETS), default='light',
                   help='internal disturbance preset, the eco_bringup robustness ladder '
                        '(default light: with none every seed is the same run)')
    p.add_argument('--workers', type=int, default=2, help='worker processes (default 2)')
    p.add_argument('--out', default='sweep', help='output directory (default ./sweep)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def _axis(args) -> S.SweepAxis | None:
    chosen = [(name, getattr(args, name)) for name in NAMED_GRIDS if getattr(args, name)]
    if args.grid:
        if len(args.grid) < 2:
            raise ValueError('--grid needs a card path and at least one value')
        chosen.append(('grid', args.grid))
    if len(chosen) > 1:
        raise ValueError('sweep one parameter at a time; got ' + ', '.join(n for n, _ in chosen))
    if not chosen:
        return None
    name, values = chosen[0]
    if name == 'grid':
        return S.SweepAxis(values[0], tuple(yaml.safe_load(v) for v in values[1:]))
    path, label = NAMED_GRIDS[name]
    return S.SweepAxis(path, tuple(values), label)


def base_card(args) -> dict:
    card = load_card_file(args.card) if args.card else {}
    for key, value in S.DISTURBANCE_PRESETS[args.disturbance].items():
        set_path(card, f'vehicle.disturbance.{key}', value)
    for key, value in args.overrides:
        set_path(card, key, value)
    resolve_card(card)  # fail now, on the options, not in every worker
    return card


def run_jobs(jobs: list[S.SweepJob], workers: int, progress: bool) -> list[dict]:
    rows: list[dict | None] = [None] * len(jobs)
    bar = _progress(len(jobs), progress)
    try:
        if workers <= 1:
            for job in jobs:
                index, row = S.run_job(job)
                rows[index] = row
                bar.advance(row)
        else:
            # fork: the workers inherit the imported cores (casadi, numpy) instead of
            # importing them again; the pool is created before the progress thread starts
            ctx = multiprocessing.get_context('fork')
            with ctx.Pool(workers) as pool:
                bar.start()
                for index, row in pool.imap_unordered(S.run_job, jobs):
                    rows[index] = row
                    bar.advance(row)
    finally:
        bar.stop()
    return [r for r in rows if r is not None]


class _Bar:
    """A rich progress bar (or nothing): one step per finished run."""

    def __init__(self, total: int, enabled: bool):
        self.progress = None
        if enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            self.progress = Progress(TextColumn('lockstep runs'), BarColumn(),
                                     MofNCompleteColumn(), TimeElapsedColumn(),
                                     TimeRemainingColumn(), TextColumn('{task.description}'),
                                     transient=False)
            self.task = self.progress.add_task('', total=total)
        self._started = False

    def start(self):
        if self.progress is not None and not self._started:
            self.progress.start()
            self._started = True

    def advance(self, row: dict):
        self.start()
        if self.progress is not None:
            last = f"{row['planner']} {row['value']} seed {row['seed']}"
            self.progress.update(self.task, advance=1, description=last)

    def stop(self):
        if self.progress is not None and self._started:
            self.progress.stop()


def _progress(total: int, enabled: bool) -> _Bar:
    return _Bar(total, enabled)


def main(args=None) -> int:
    parser = build_parser()
    opts = parser.parse_args(args)
    if opts.seeds < 1 or opts.workers < 1:
        parser.error('--seeds and --workers must be >= 1')
    try:
        axis = _axis(opts)
        card = base_card(opts)
    except (ValueError, CardSectionError, OSError, yaml.YAMLError) as err:
        print(f'eco-sweep: {err}', file=sys.stderr)
        return 2
    if opts.disturbance == 'none' and opts.seeds > 1 and not _has_random(card):
        print('eco-sweep: note: no disturbance and no V2X randomness: every seed gives the '
              'same run', file=sys.stderr)
    seeds = list(range(opts.seed_base, opts.seed_base + opts.seeds))
    jobs = S.build_jobs(card, opts.planners, axis, seeds)
    try:
        check_cells(jobs)
    except (ValueError, CardSectionError) as err:
        print(f'eco-sweep: {err}', file=sys.stderr)
        return 2
    started = time.perf_counter()
    rows = run_jobs(jobs, opts.workers, progress=not opts.no_progress)
    parameter = axis.name if axis is not None else '(none)'
    cells = S.aggregate(rows, parameter)
    meta = {'planners': opts.planners, 'parameter': parameter,
            'card_path': axis.path if axis is not None else None,
            'values': list(axis.values) if axis is not None else [None], 'seeds': seeds,
            'disturbance': opts.disturbance, 'overrides': dict(opts.overrides),
            'card': opts.card, 'workers': opts.workers,
            'wall_time_s': time.perf_counter() - started}
    paths = S.write_outputs(Path(opts.out), meta, rows, cells)
    print(S.cell_table(cells), end='')
    for path in paths:
        print(f'wrote {path}')
    failed = [r for r in rows if r['error'] or r['R'] is None and r['G'] is None]
    for r in failed:
        print(f"eco-sweep: {r['planner']} {r['value']} seed {r['seed']}: "
              f"{r['error'] or 'indicator undefined'}", file=sys.stderr)
    return 1 if failed else 0


def check_cells(jobs: list[S.SweepJob]) -> None:
    """Build each cell's config once here, so a bad planner or grid value is an option
    error (exit 2), not a column of failed rows."""
    from eco_planner_pkg.registry import UnknownPlannerError, planner_class

    from eval_recorder.lockstep import LockstepConfig

    seen = set()
    for job in jobs:
        key = (job.planner, S._key(job.value))
        if key in seen:
            continue
        seen.add(key)
        LockstepConfig.from_card(job.card)
        try:
            planner_class(job.planner)
        except UnknownPlannerError as err:
            raise ValueError(str(err)) from None


def _has_random(card: dict) -> bool:
    v2x = resolve_card(card)['scenario']['v2x']
    return any(float(v2x[k]) > 0 for k in ('loss', 'noise_s', 'latency_jitter_s'))


if __name__ == '__main__':
    raise SystemExit(main())
