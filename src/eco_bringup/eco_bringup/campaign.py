"""eco-campaign NAME: a set of eco-run runs, one per (test, planner), with resume.

A campaign definition (config/campaigns/NAME.yaml) names a base card, the planners and
the tests, each test a set of card overrides. The campaign directory
(<runs>/campaigns/NAME/) holds state.json, the generated card of every run, one run
directory per (test, planner), and the combined table and comparison plots.

Resume: state.json records each run's status. A run that completed is never run again;
one that was interrupted (status running) or failed is run again in a fresh run
directory, the old one kept beside it. The definition's fingerprint is stored, so a
changed definition is refused instead of mixing results of two different campaigns.

Repeats: `--repeat N` runs every (test, planner) with the seeds seed … seed + N − 1 (run
ids TEST-PLANNER-sSEED); the table gives mean, spread and 95 % CI per cell. `--lockstep`
runs the same cards in the lockstep simulator instead of the full graph (seconds instead
of ~45 s per run; docs/packages/eco_bringup_sim.md lists the differences), on
`--backend local|ray`, resumable, with the sweep's tables (<campaign dir>/lockstep/).
Disturbances: a definition's or test's `disturbance:` names a ladder step
(config/ladders.yaml, eco_bringup.ladders); `--disturbance STEP` sets the base one.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from eco_bringup import ladders
from eco_bringup.card import (
    RUN_KINDS,
    apply_overrides,
    default_runs_dir,
    parse_card,
    planner_name_problems,
    read_yaml,
    select_planner,
    utc_stamp,
)
from eco_bringup.outcome import Exit, read_run_summary
from eco_bringup.schema import CardError

STATE_VERSION = 1


@dataclass(frozen=True)
class TestDef:
    id: str
    label: str
    overrides: dict
    disturbance: str = ''     # a ladder step (config/ladders.yaml), '' = the base one


@dataclass(frozen=True)
class CampaignDef:
    name: str
    kind: str
    description: str
    base_card: Path
    planners: tuple[str, ...]
    seed: int
    base_overrides: dict
    tests: tuple[TestDef, ...]
    source: Path
    disturbance: str = ''     # the base ladder step of every test


@dataclass(frozen=True)
class PlannedRun:
    id: str
    test: TestDef
    planner: str
    card: dict        # the merged card document (validated)
    seed: int = 1


def campaigns_dir() -> Path:
    return Path(__file__).resolve().parent.parent / 'config' / 'campaigns'


def installed_campaigns_dir() -> Path | None:
    from eco_bringup.node_params import package_share
    share = package_share('eco_bringup')
    if share is None:
        return None
    path = share / 'config' / 'campaigns'
    return path if path.is_dir() else None


def find_definition(name_or_path: str) -> Path:
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') and path.is_file():
        return path
    for folder in (installed_campaigns_dir(), campaigns_dir()):
        if folder is not None and (folder / f'{name_or_path}.yaml').is_file():
            return folder / f'{name_or_path}.yaml'
    known = sorted(p.stem for p in campaigns_dir().glob('*.yaml'))
    raise CardError([f'no campaign {name_or_path!r} (known: {", ".join(known)}; or give a '
                     'path to a campaign YAML)'])


def load_definition(path: Path) -> CampaignDef:
    data = read_yaml(path)
    problems: list[str] = []
    allowed = {'name', 'kind', 'description', 'base_card', 'planners', 'seed',
               'base_overrides', 'tests', 'disturbance'}
    for key in data:
        if key not in allowed:
            problems.append(f'{key}: unknown key (known keys: {", ".join(sorted(allowed))})')
    name = data.get('name', path.stem)
    kind = data.get('kind', 'resilience')
    if kind not in RUN_KINDS:
        problems.append(f'kind: {kind!r} is not one of {", ".join(RUN_KINDS)}')
    planners = data.get('planners', ['optimization', 'analytical'])
    if not isinstance(planners, list) or not planners:
        problems.append('planners: must be a non-empty list')
        planners = []
    problems.extend(planner_name_problems(planners, 'planners'))
    seed = data.get('seed', 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        problems.append(f'seed: must be a non-negative integer, got {seed!r}')
    base = data.get('base_card')
    if not isinstance(base, str):
        problems.append('base_card: missing (a card path, relative to the campaign file)')
        base_path = Path()
    else:
        base_path = (path.parent / base).resolve()
        if not base_path.is_file():
            problems.append(f'base_card: {base_path} does not exist')
    base_overrides = data.get('base_overrides') or {}
    if not isinstance(base_overrides, dict):
        problems.append('base_overrides: must be a mapping of card key paths to values')
        base_overrides = {}
    tests_raw = data.get('tests')
    tests = []
    if not isinstance(tests_raw, list) or not tests_raw:
        problems.append('tests: must be a non-empty list')
        tests_raw = []
    seen_ids = set()
    for i, t in enumerate(tests_raw):
        if not isinstance(t, dict) or not isinstance(t.get('id'), str):
            problems.append(f'tests[{i}]: needs an id (string)')
            continue
        if t['id'] in seen_ids:
            problems.append(f'tests[{i}].id: duplicate id {t["id"]!r}')
        seen_ids.add(t['id'])
        extra = set(t) - {'id', 'label', 'overrides', 'disturbance'}
        if extra:
            problems.append(f'tests[{i}]: unknown keys {", ".join(sorted(extra))}')
        overrides = t.get('overrides') or {}
        if not isinstance(overrides, dict):
            problems.append(f'tests[{i}].overrides: must be a mapping')
            overrides = {}
        step = str(t.get('disturbance') or '')
        if step and step not in ladders.steps():
            problems.append(f'tests[{i}].disturbance: no ladder step {step!r} (known: '
                            f'{", ".join(ladders.steps())})')
        tests.append(TestDef(t['id'], str(t.get('label', t['id'])), overrides, step))
    base_step = str(data.get('disturbance') or '')
    if base_step and base_step not in ladders.steps():
        problems.append(f'disturbance: no ladder step {base_step!r} (known: '
                        f'{", ".join(ladders.steps())})')
    if problems:
        raise CardError(problems, str(path))
    return CampaignDef(name, kind, str(data.get('description', '')), base_path,
                       tuple(planners), seed, base_overrides, tuple(tests), path, base_step)


def plan_runs(defn: CampaignDef, repeat: int = 1) -> list[PlannedRun]:
    """Every (test, planner, seed) run with its validated card; errors name the test.
    One repeat keeps the run ids TEST-PLANNER; more are TEST-PLANNER-sSEED."""
    base = read_yaml(defn.base_card)
    base = apply_overrides(base, ladders.step(defn.disturbance or ladders.NONE))
    base = apply_overrides(base, defn.base_overrides)
    runs = []
    problems = []
    seeds = range(defn.seed, defn.seed + repeat)
    for test in defn.tests:
        for planner in defn.planners:
            for seed in seeds:
                run_id = f'{test.id}-{planner}' + (f'-s{seed}' if repeat > 1 else '')
                data = apply_overrides(base, ladders.step(test.disturbance or ladders.NONE))
                data = select_planner(apply_overrides(data, test.overrides), planner)
                data = apply_overrides(data, {'name': f'{defn.name}-{run_id}',
                                              'run.kind': defn.kind, 'run.seed': seed,
                                              'description': f'{defn.name}: {test.label}, '
                                                             f'{planner}'})
                try:
                    parse_card(data, f'{defn.source} test {test.id} ({planner})')
                except CardError as err:
                    problems.extend(f'tests.{test.id} ({planner}): {p}' for p in err.problems)
                    break
                runs.append(PlannedRun(run_id, test, planner, data, seed))
    if problems:
        raise CardError(problems, str(defn.source))
    return runs


def fingerprint(runs: list[PlannedRun]) -> str:
    text = json.dumps([(r.id, r.card) for r in runs], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class CampaignState:
    path: Path
    data: dict = field(default_factory=dict)

    @classmethod
    def open(cls, path: Path, name: str, print_: str) -> CampaignState:
        if path.is_file():
            data = json.loads(path.read_text())
            if data.get('fingerprint') != print_:
                raise CardError([
                    f'{path}: this campaign directory holds runs of a different definition '
                    f'(fingerprint {data.get("fingerprint")} vs {print_}); pass --fresh to '
                    'start over (the old directory is kept, renamed) or --campaign-dir to use '
                    'another'])
            return cls(path, data)
        return cls(path, {'version': STATE_VERSION, 'campaign': name, 'fingerprint': print_,
                          'created': utc_stamp(), 'runs': {}})

    def run(self, run_id: str) -> dict:
        return self.data['runs'].setdefault(run_id, {'status': 'pending', 'attempts': 0})

    def save(self) -> None:
        tmp = self.path.with_suffix('.tmp')
        tmp.write_text(json.dumps(self.data, indent=2))
        os.replace(tmp, self.path)  # atomic: an interrupt never leaves half a state file


class CampaignInterrupted(Exception):
    pass


def _eco_run_argv(card_file: Path, run_dir: Path, allow_network: bool) -> list[str]:
    argv = [sys.executable, '-m', 'eco_bringup.run_cli', str(card_file),
            '--run-dir', str(run_dir)]
    if allow_network:
        argv.append('--allow-network')
    return argv


def execute(runs: list[PlannedRun], camp_dir: Path, state: CampaignState,
            allow_network: bool, retry_failed: bool, log=print, runner=_eco_run_argv) -> None:
    """Run every run not completed yet; `runner(card_file, run_dir, allow_network)` is argv."""
    cards_dir = camp_dir / 'cards'
    cards_dir.mkdir(parents=True, exist_ok=True)
    stop = {'flag': False}
    child: dict = {}

    def on_signal(signum, frame):
        stop['flag'] = True
        proc = child.get('proc')
        if proc is not None and proc.poll() is None and signum == signal.SIGTERM:
            proc.send_signal(signal.SIGINT)  # Ctrl-C reaches it from the terminal already

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        for index, run in enumerate(runs, 1):
            entry = state.run(run.id)
            if entry['status'] == 'done':
                log(f'[{index}/{len(runs)}] {run.id}: done earlier, skipped')
                continue
            if entry['status'] == 'failed' and not retry_failed:
                log(f'[{index}/{len(runs)}] {run.id}: failed earlier, kept (--no-retry)')
                continue
            run_dir = camp_dir / 'runs' / run.id
            if run_dir.exists():
                aside = run_dir.with_name(f'{run.id}.{entry["status"]}-{entry["attempts"]}')
                run_dir.rename(aside)
                entry.setdefault('earlier_run_dirs', []).append(str(aside))
            card_file = cards_dir / f'{run.id}.yaml'
            card_file.write_text(yaml.safe_dump(run.card, sort_keys=False))
            entry.update(status='running', attempts=entry['attempts'] + 1,
                         run_dir=str(run_dir), started=utc_stamp())
            state.save()
            log(f'[{index}/{len(runs)}] {run.id}: {run.test.label}, {run.planner}')
            t_start = time.monotonic()
            with open(camp_dir / 'campaign.log', 'a') as out:
                out.write(f'--- {run.id} {utc_stamp()}\n')
                out.flush()
                proc = subprocess.Popen(runner(card_file, run_dir, allow_network),
                                        stdout=out, stderr=subprocess.STDOUT)
                child['proc'] = proc
                code = proc.wait()
                child.pop('proc', None)
            summary = read_run_summary(run_dir)
            entry.update(exit_code=code, seconds=round(time.monotonic() - t_start, 1),
                         cause=summary.get('cause', ''), finished=utc_stamp())
            if code == Exit.INTERRUPTED or stop['flag']:
                entry['status'] = 'running'  # resumed as not completed
                state.save()
                raise CampaignInterrupted(run.id)
            entry['status'] = 'done' if code == 0 and (run_dir / 'report.json').is_file() \
                else 'failed'
            state.save()
            verdict = 'ok' if entry['status'] == 'done' else f'FAILED (exit {code})'
            log(f'    {verdict} in {entry["seconds"]:.0f} s: {entry["cause"]}')
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def main(args=None) -> int:
    parser = argparse.ArgumentParser(
        prog='eco-campaign',
        description='Run a campaign of test cards (one run per test and planner) and write '
                    'the combined table and comparison plots. Interrupted campaigns resume.')
    parser.add_argument('name', nargs='?', help='campaign name (config/campaigns/NAME.yaml) '
                        'or path to a campaign YAML')
    parser.add_argument('--list', action='store_true', help='list the known campaigns')
    parser.add_argument('--output-dir', help='runs root (default $ECO_RUNS_DIR or ./runs)')
    parser.add_argument('--campaign-dir', help='exact campaign directory')
    parser.add_argument('--fresh', action='store_true',
                        help='start over: the existing campaign directory is renamed, not '
                             'deleted')
    parser.add_argument('--no-retry', action='store_true',
                        help='on resume, keep failed runs instead of running them again')
    parser.add_argument('--only', action='append', default=[], metavar='RUN_ID',
                        help='run only these run ids (e.g. s1-optimization); repeatable')
    parser.add_argument('--allow-network', action='store_true',
                        help='passed to eco-run (see eco-run --help)')
    parser.add_argument('--dry-run', action='store_true',
                        help='validate and list the runs, start nothing')
    parser.add_argument('--repeat', type=int, default=1, metavar='N',
                        help='run every (test, planner) with N seeds (seed … seed + N − 1); '
                             'the tables give mean, spread and 95 %% CI per cell')
    parser.add_argument('--disturbance', metavar='STEP',
                        help='base disturbance ladder step of every test (config/ladders.yaml)')
    parser.add_argument('--planners', nargs='+', metavar='PLUGIN',
                        help='the planner plugins to run instead of the campaign\'s own (any '
                             'installed entry point of eco_planner.planners); the default '
                             'directory then names them')
    parser.add_argument('--lockstep', action='store_true',
                        help='run the cards in the lockstep simulator (simulated time, no ROS '
                             'graph) instead of eco-run; writes <campaign dir>/lockstep/')
    from eco_bringup.sim.sweep_cli import add_backend_options
    add_backend_options(parser)
    opts = parser.parse_args(sys.argv[1:] if args is None else args)
    if opts.repeat < 1 or opts.workers < 1:
        parser.error('--repeat and --workers must be >= 1')
    if not opts.lockstep and (opts.backend != 'local' or opts.address):
        parser.error('--backend and --address are for --lockstep (the full graph runs one '
                     'eco-run at a time)')
    if opts.list or not opts.name:
        for path in sorted(campaigns_dir().glob('*.yaml')):
            desc = (yaml.safe_load(path.read_text()) or {}).get('description', '')
            print(f'{path.stem}: {desc}')
        return 0 if opts.list else Exit.BAD_CARD
    try:
        defn = load_definition(find_definition(opts.name))
        if opts.disturbance:
            ladders.step(opts.disturbance)
            defn = dataclasses.replace(defn, disturbance=opts.disturbance)
        if opts.planners:
            problems = planner_name_problems(opts.planners, '--planners')
            if problems:
                raise CardError(problems)
            defn = dataclasses.replace(defn, planners=tuple(dict.fromkeys(opts.planners)))
        runs = plan_runs(defn, opts.repeat)
    except CardError as err:
        print(f'eco-campaign: {err}', file=sys.stderr)
        return Exit.BAD_CARD
    if opts.only:
        unknown = set(opts.only) - {r.id for r in runs}
        if unknown:
            print(f'eco-campaign: unknown run ids {", ".join(sorted(unknown))} (known: '
                  f'{", ".join(r.id for r in runs)})', file=sys.stderr)
            return Exit.BAD_CARD
        runs = [r for r in runs if r.id in opts.only]
    root = Path(opts.output_dir) if opts.output_dir else default_runs_dir()
    default_name = defn.name + ''.join(f'+{p}' for p in defn.planners) if opts.planners \
        else defn.name
    camp_dir = (Path(opts.campaign_dir) if opts.campaign_dir
                else root / 'campaigns' / default_name).resolve()
    if opts.lockstep and not opts.campaign_dir:
        camp_dir = camp_dir.with_name(camp_dir.name + '-lockstep')
    if opts.dry_run:
        print(f'campaign {defn.name} ({defn.kind}) -> {camp_dir}')
        for r in runs:
            print(f'  {r.id}: {r.test.label}, {r.planner}, seed {r.seed}')
        return 0
    if opts.lockstep:
        return run_lockstep_campaign(defn, runs, camp_dir, opts)
    if opts.fresh and camp_dir.exists():
        aside = camp_dir.with_name(f'{camp_dir.name}.{utc_stamp()}')
        camp_dir.rename(aside)
        print(f'eco-campaign: previous campaign directory kept as {aside}')
    camp_dir.mkdir(parents=True, exist_ok=True)
    all_runs = plan_runs(defn, opts.repeat)
    try:
        state = CampaignState.open(camp_dir / 'state.json', defn.name, fingerprint(all_runs))
    except CardError as err:
        print(f'eco-campaign: {err}', file=sys.stderr)
        return Exit.BAD_CARD
    state.save()
    print(f'eco-campaign: {defn.name}: {len(runs)} runs -> {camp_dir}')
    t_start = time.monotonic()
    try:
        execute(runs, camp_dir, state, opts.allow_network, not opts.no_retry)
    except CampaignInterrupted as err:
        print(f'eco-campaign: interrupted during {err}; run the same command again to resume '
              '(completed runs are skipped)')
        return Exit.INTERRUPTED
    from eco_bringup.campaign_report import write_campaign_report
    failures = write_campaign_report(defn, all_runs, state, camp_dir)
    print(f'eco-campaign: finished in {time.monotonic() - t_start:.0f} s; table: '
          f'{camp_dir / "summary.md"}')
    if failures:
        print('eco-campaign: not completed: ' + '; '.join(failures), file=sys.stderr)
        return Exit.NO_REPORT
    return 0


def run_lockstep_campaign(defn: CampaignDef, runs: list[PlannedRun], camp_dir: Path,
                          opts) -> int:
    """The campaign's cards as lockstep jobs (resumable rows, the sweep's tables)."""
    from eco_bringup.sim import runner
    from eco_bringup.sim import sweep as S
    jobs = [S.SweepJob(i, r.planner, None, r.seed, r.card, r.test.id, 'test')
            for i, r in enumerate(runs)]
    out = camp_dir / 'lockstep'
    print(f'eco-campaign: {defn.name}: {len(jobs)} lockstep runs -> {out}')
    try:
        rows, skipped, wall = runner.run_all(
            S.run_job, jobs, out, backend=opts.backend, workers=opts.workers,
            address=opts.address, progress=not opts.no_progress, columns=S.ROW_COLUMNS,
            describe=lambda r: f"{r['test']} {r['planner']} seed {r['seed']}")
    except runner.BackendError as err:
        print(f'eco-campaign: {err}', file=sys.stderr)
        return Exit.BAD_CARD
    seeds = sorted({r.seed for r in runs})
    meta = {'campaign': defn.name, 'kind': defn.kind, 'planners': list(defn.planners),
            'parameter': 'test', 'values': [t.id for t in defn.tests],
            'cells_per_planner': len(defn.tests), 'seeds': seeds,
            'disturbance': defn.disturbance or 'per test: ' + ', '.join(
                f'{t.id} {t.disturbance or "none"}' for t in defn.tests),
            'overrides': defn.base_overrides, 'backend': opts.backend,
            'address': opts.address, 'workers': opts.workers, 'skipped': skipped,
            'wall_time_s': wall, 'labels': {t.id: t.label for t in defn.tests}}
    failed = S.finish(out, meta, rows, 'eco-campaign',
                      title=f'# Campaign {defn.name} (lockstep)\n\n{defn.description}')
    return Exit.NO_REPORT if failed else 0

if __name__ == '__main__':
    sys.exit(main())
