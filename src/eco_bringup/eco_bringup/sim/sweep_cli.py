"""eco-sweep: Monte-Carlo sweep of lockstep runs over seeds and a grid of one parameter.

    eco-sweep --planners optimization analytical --red-extension 0 2 4 6 --seeds 20
    eco-sweep --delay 0 0.1 0.2 0.3 --seeds 10 --out runs/sweep-delay
    eco-sweep --red-extension 0 4 --seeds 5 --backend ray [--address ray://head:10001]
    eco-sweep --scenario sumo-actuated --demand 300 900 1500 --seeds 100

Writes rows.parquet (one row per run), summary.md/.csv/.parquet (per cell: mean, std and
95 % CI), differences.csv (planner differences), sweep.json and sweep_indicators.png to
--out. Each run is a lockstep simulation (eco_bringup.sim.lockstep) of the card (--card,
default: the default card) with the planner, the grid value and the seed set; rows depend
only on that, so a sweep gives the same rows on every backend and worker count. Run the
same command again after an interruption: finished rows are kept and skipped. Exit 0 when
every run was evaluated, 1 when some were not (their rows say why), 2 on bad options.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from eco_bringup import ladders
from eco_bringup.card import Card, read_yaml
from eco_bringup.schema import CardError, set_path
from eco_bringup.sim import runner
from eco_bringup.sim import sweep as S
from eco_bringup.sim.lockstep import LockstepConfig

# Named grids: option -> (card path, label). --grid PATH V... covers any other card key.
NAMED_GRIDS = {
    'red_extension': ('scenario.red_extension.seconds', 'red extension (s)'),
    'delay': ('vehicle.disturbance.actuator_delay_s', 'actuator delay (s)'),
    'v2x_latency': ('scenario.v2x.latency_s', 'V2X latency (s)'),
    'v2x_loss': ('scenario.v2x.loss', 'V2X loss'),
    'speed_noise': ('vehicle.disturbance.speed_noise', 'speed noise (m/s)'),
    # scenario.signal.source sumo: the major road's through flow (N-S + S-N)
    'demand': ('scenario.signal.sumo.major_vph', 'major road demand (veh/h)'),
    # ... and the ego's own movement (W-E): the queue it meets (cards with a lead)
    'queue': ('scenario.signal.sumo.queue_vph', "queue demand on the ego's movement (veh/h)"),
}


def _override(text: str) -> tuple[str, object]:
    if '=' not in text:
        raise argparse.ArgumentTypeError(f'{text!r}: an override is key.path=value')
    key, value = text.split('=', 1)
    return key.strip(), yaml.safe_load(value)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='eco-sweep', description=__doc__.split('\n')[0])
    p.add_argument('--card', help='base test card (eco_bringup YAML); default: the default card')
    p.add_argument('--scenario', metavar='NAME', help="a shipped card by name instead of "
                   "--card (eco_bringup's config/cards/NAME.yaml, e.g. sumo-actuated)")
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
    p.add_argument('--demand', nargs='+', type=float, metavar='VPH',
                   help='SUMO scenarios: veh/h through the major road, both directions '
                        '(scenario.signal.sumo.major_vph), e.g. 300 900 1500')
    p.add_argument('--queue', nargs='+', type=float, metavar='VPH',
                   help="SUMO scenarios: veh/h on the ego's own movement W-E, the queue ahead "
                        '(scenario.signal.sumo.queue_vph; with scenario.lead.source sumo, e.g. '
                        '--scenario sumo-queue --queue 300 600 900)')
    p.add_argument('--grid', nargs='+', metavar=('PATH', 'VALUE'),
                   help='any card path and its values, e.g. --grid scenario.v2x.noise_s 0 0.5 1')
    p.add_argument('--seeds', type=int, default=10, help='runs per cell (default 10)')
    p.add_argument('--seed-base', type=int, default=1, help='first seed (default 1)')
    p.add_argument('--disturbance', choices=list(ladders.steps()), default='light',
                   help='internal disturbance step of a ladder (config/ladders.yaml; default '
                        'light: with none every seed is the same run)')
    add_backend_options(p)
    p.add_argument('--out', default='sweep', help='output directory (default ./sweep); an '
                   'existing one is resumed (finished rows skipped)')
    return p


def add_backend_options(p: argparse.ArgumentParser) -> None:
    """--backend, --address, --workers, --no-progress: shared with eco-campaign --lockstep."""
    p.add_argument('--backend', choices=runner.BACKENDS, default='local',
                   help='local processes (default, no Ray needed) or Ray (make setup-ray)')
    p.add_argument('--address', help='an existing Ray cluster (ray.init address, e.g. '
                   'ray://head:10001 or auto); default: a local Ray with --workers CPUs')
    p.add_argument('--workers', type=int, default=2, help='worker processes / local Ray CPUs '
                   '(default 2)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')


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
    if args.scenario and args.card:
        raise ValueError('--scenario names a shipped card: give it or --card, not both')
    path = shipped_card(args.scenario) if args.scenario else args.card
    card = read_yaml(path) if path else {}
    for key, value in ladders.step(args.disturbance).items():
        set_path(card, key, value, Card)
    for key, value in args.overrides:
        set_path(card, key, value, Card)
    LockstepConfig.from_card(card)  # fail now, on the options, not in every worker
    return card


def shipped_card(name: str) -> str:
    """The path of eco_bringup's shipped card NAME; ValueError listing them otherwise."""
    from eco_common.formatting import did_you_mean

    from eco_bringup.launch_support import default_card
    cards = Path(default_card()).parent
    known = sorted(p.stem for p in cards.glob('*.yaml'))
    if name not in known:
        raise ValueError(f'--scenario: no shipped card {name!r}{did_you_mean(name, known)}; '
                         f'shipped: {", ".join(known)}')
    return str(cards / f'{name}.yaml')


def run_sweep(jobs: list[S.SweepJob], out: Path, opts) -> tuple[list[dict], int, float]:
    """Run (or resume) the jobs on the chosen backend; rows in job order."""
    return runner.run_all(
        S.run_job, jobs, out, backend=opts.backend, workers=opts.workers,
        address=opts.address, progress=not opts.no_progress, columns=S.ROW_COLUMNS,
        describe=lambda r: ' '.join(str(x) for x in (r['test'], r['planner'], r['value'],
                                                     f"seed {r['seed']}") if x not in ('', None)))


def main(args=None) -> int:
    parser = build_parser()
    opts = parser.parse_args(args)
    if opts.seeds < 1 or opts.workers < 1:
        parser.error('--seeds and --workers must be >= 1')
    try:
        axis = _axis(opts)
        card = base_card(opts)
    except (ValueError, CardError, OSError, yaml.YAMLError) as err:
        print(f'eco-sweep: {err}', file=sys.stderr)
        return 2
    if opts.disturbance == 'none' and opts.seeds > 1 and not _has_random(card):
        print('eco-sweep: note: no disturbance and no V2X randomness: every seed gives the '
              'same run', file=sys.stderr)
    seeds = list(range(opts.seed_base, opts.seed_base + opts.seeds))
    jobs = S.build_jobs(card, opts.planners, axis, seeds)
    try:
        check_cells(jobs)
    except (ValueError, CardError) as err:
        print(f'eco-sweep: {err}', file=sys.stderr)
        return 2
    out = Path(opts.out)
    try:
        rows, skipped, wall = run_sweep(jobs, out, opts)
    except runner.BackendError as err:
        print(f'eco-sweep: {err}', file=sys.stderr)
        return 2
    parameter = axis.name if axis is not None else '(none)'
    meta = {'planners': opts.planners, 'parameter': parameter,
            'card_path': axis.path if axis is not None else None,
            'values': list(axis.values) if axis is not None else [None], 'seeds': seeds,
            'disturbance': opts.disturbance, 'overrides': dict(opts.overrides),
            'card': opts.card or opts.scenario, 'workers': opts.workers, 'backend': opts.backend,
            'address': opts.address, 'skipped': skipped, 'wall_time_s': wall}
    return 1 if S.finish(out, meta, rows, 'eco-sweep') else 0


def check_cells(jobs: list[S.SweepJob]) -> None:
    """Build each cell's config once here, so a bad planner or grid value is an option
    error (exit 2), not a column of failed rows."""
    from eco_planner_pkg.registry import UnknownPlannerError, planner_class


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
    v2x = LockstepConfig.from_card(card).card.scenario.v2x
    return v2x.loss > 0 or v2x.noise_s > 0 or v2x.latency_jitter_s > 0


if __name__ == '__main__':
    raise SystemExit(main())
