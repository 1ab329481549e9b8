"""N full-graph runs of the default card, one line per run and a pooled line: the one run
loop of tools/bench-planner-node and tools/bench-control-gaps.

Each run is `tools/netns-run eco-run <card>` of TREE (any built checkout), started from a
clean environment that sources TREE's own tools/eco_env.sh, so a baseline tree runs its own
packages and config files. The bags are read here, with this tree's libraries: the planner's
fallback causes through eco_planner_pkg.status.fallback_cause (the one parser), the bag
through eco_bag.bag_reader.

  python3 tools/eco_full_graph.py planner-node N [TREE] [eco-run options...]
  python3 tools/eco_full_graph.py control-gaps N [TREE]

planner-node: the planner node's replan time (solve_ms on /planning/status) per run and
pooled, and its fallbacks by cause (issue 26: p99 <= 2 ms, 0 deadline fallbacks over 20).
control-gaps: with one busy-loop process beside the graph, the tracker's deadline misses
(control steps > 80 ms apart), its largest command gap, the ECU's command timeouts and the
planner's fallbacks by cause. Figures: docs/BENCHMARKS.md.
"""
from __future__ import annotations

import argparse
import os
import re
import shlex
import signal
import subprocess
import sys
import tempfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from eco_bag.bag_reader import decode, load_run, read_raw
from eco_planner_pkg.status import fallback_cause

CARD = 'src/eco_bringup/config/cards/default.yaml'
RUN_TIMEOUT_S = 300   # one run takes ~50 s; a hung one is ended and reported
STOP_GRACE_S = 30     # what a stopped run gets to end its parts before they are killed
# what the tracker logs for a control step more than 80 ms after the one before
TRACKER_MISS = 'the process was not scheduled'
# the environment a run keeps: the bench's own switches; the rest comes from TREE's eco_env.sh
KEPT = ('HOME', 'TERM', 'LANG', 'TMPDIR')


@dataclass
class Run:
    index: int
    directory: Path | None
    outcome: str      # eco-run's verdict line ('eco-run: PASS: ...'), or why the run ended


def full_graph_runs(n: int, tree: Path, eco_run_args: list[str], work: Path):
    """Yield each of n runs of the default card as it ends."""
    env = {k: v for k, v in os.environ.items()
           if k in KEPT or (k.startswith('ECO_') and k != 'ECO_WS')}
    env['PATH'] = '/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin'
    command = ('source tools/eco_env.sh && exec tools/netns-run eco-run '
               + shlex.join([CARD, *eco_run_args]))
    for i in range(1, n + 1):
        log = work / f'{i}.log'
        with log.open('w') as out:
            # its own session: a timeout or a Ctrl-C here stops the whole run, not only bash
            proc = subprocess.Popen(['bash', '-c', command], cwd=tree, env=env, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
            timed_out = ''
            try:
                proc.wait(timeout=RUN_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                timed_out = f'run timed out after {RUN_TIMEOUT_S} s'
                out.write(f'\n{timed_out}\n')
                out.flush()
                _stop(proc)
            except KeyboardInterrupt:
                _stop(proc)
                raise
        text = log.read_text(errors='replace')
        found = re.findall(r'run directory: (\S+)', text)
        verdicts = re.findall(r'^eco-run: .*$', text, re.MULTILINE)
        lines = [line for line in text.splitlines() if line.strip()]
        outcome = timed_out or (verdicts[-1] if verdicts else lines[-1] if lines else
                                'no output')
        yield Run(i, Path(found[-1]) if found else None, outcome)


def _stop(proc: subprocess.Popen) -> None:
    """Stop a run as Ctrl-C would: SIGTERM, which eco-run handles as Ctrl-C (its parts end
    in order) and which, unlike SIGINT, a parent started in the background does not pass on
    ignored; then for good after STOP_GRACE_S or a second Ctrl-C."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=STOP_GRACE_S)
    except (subprocess.TimeoutExpired, KeyboardInterrupt):
        pass
    except ProcessLookupError:
        return
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def planner_status(run_dir: Path) -> tuple[list[float], Counter]:
    """The planner's replan times (ms) and its fallbacks by cause, from a run's bag (the
    bench's own reader, eco_bag.bag_reader)."""
    solve, causes = [], Counter()
    for _t, values in load_run(run_dir).planning_status:
        if values.get('solve_ms'):
            solve.append(float(values['solve_ms']))
        if values.get('fallback') == 'true':
            causes[fallback_cause(values.get('status', '')) or 'unnamed'] += 1
    return solve, causes


def last_control_status(bag: Path) -> dict[str, str]:
    """The tracker's last /control/status entries, from one bag file."""
    messages, _, _ = read_raw(bag, topics=['/control/status'])
    if not messages:
        return {}
    return {kv.key: kv.value for kv in decode(messages[-1]).status[0].values}


def _log_text(path: Path) -> str:
    """A node's log, or '' for a node the run never started (a run that ended early)."""
    try:
        return path.read_text(errors='replace')
    except FileNotFoundError:
        return ''


def _verdict(outcome: str) -> str:
    return outcome.split(':')[1].strip().split()[0] if ':' in outcome else outcome


def runs_with_bags(n: int, tree: Path, eco_run_args: list[str], work: Path):
    """Yield (run, its bag file) of each run that left one; a line for each that did not."""
    for run in full_graph_runs(n, tree, eco_run_args, work):
        bag = run.directory / 'run.mcap' if run.directory else None
        if bag is None or not bag.is_file():
            print(f'run {run.index}: {run.outcome} | no bag (log: {work}/{run.index}.log)',
                  flush=True)
            continue
        yield run, bag


def planner_node(n: int, tree: Path, eco_run_args: list[str], work: Path) -> int:
    pooled, all_causes = [], Counter()
    for run, _bag in runs_with_bags(n, tree, eco_run_args, work):
        ms, causes = planner_status(run.directory)
        pooled += ms
        all_causes += causes
        if not ms:
            print(f'run {run.index}: {_verdict(run.outcome)} | no replan timed | planner '
                  f'fallbacks {dict(causes) or 0}', flush=True)
            continue
        print(f'run {run.index}: {_verdict(run.outcome)} | {len(ms)} replans, median '
              f'{np.median(ms):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms, max '
              f'{max(ms):.2f} ms | planner fallbacks {dict(causes) or 0}', flush=True)
    if pooled:
        print(f'{n} runs pooled: {len(pooled)} replans, median {np.median(pooled):.2f} ms, '
              f'p99 {np.percentile(pooled, 99):.2f} ms, max {max(pooled):.2f} ms | planner '
              f'fallbacks {dict(all_causes) or 0}')
    return 0


def control_gaps(n: int, tree: Path, eco_run_args: list[str], work: Path) -> int:
    # one CPU-bound process beside the graph for the whole series
    hog = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
    try:
        for run, bag in runs_with_bags(n, tree, eco_run_args, work):
            _, causes = planner_status(run.directory)
            logs = run.directory / 'logs'
            misses = _log_text(logs / 'tracker.log').count(TRACKER_MISS)
            timeouts = re.findall(r'timeouts=(\d+)', _log_text(logs / 'ecu.log'))
            status = last_control_status(bag)
            gap = status.get('max_command_gap_ms', '?')
            # the longest wait the middleware made the tracker's status publisher thread
            # take, while the commands went on (eco_common.detached_publisher)
            held = status.get('status_publish_max_ms', '?')
            print(f'run {run.index}: {_verdict(run.outcome)} | deadline misses {misses} | '
                  f'max command gap {gap} ms | longest status publish {held} ms | ECU timeouts '
                  f'{timeouts[-1] if timeouts else "?"} | planner fallbacks '
                  f'{dict(causes) or 0}', flush=True)
    finally:
        hog.kill()
        hog.wait()
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='eco_full_graph.py', description=__doc__.split('\n')[0])
    ap.add_argument('what', choices=('planner-node', 'control-gaps'))
    ap.add_argument('n', type=int, help='how many runs')
    ap.add_argument('tree', nargs='?', default=str(Path(__file__).resolve().parents[1]),
                    help='a built checkout (default: this one)')
    ap.add_argument('eco_run_args', nargs=argparse.REMAINDER,
                    help='eco-run options for every run, e.g. --set KEY=VALUE')
    args = ap.parse_args(argv)
    tree = Path(args.tree).resolve()
    if args.n < 1:
        ap.error('n: at least one run')
    if not (tree / 'tools' / 'eco_env.sh').is_file() or not (tree / 'install').is_dir():
        ap.error(f'{tree}: not a built checkout (tools/eco_env.sh and install/ expected)')
    work = Path(tempfile.mkdtemp(prefix='eco-full-graph-'))
    run = planner_node if args.what == 'planner-node' else control_gaps
    try:
        return run(args.n, tree, args.eco_run_args, work)
    except KeyboardInterrupt:
        print(f'eco_full_graph.py: interrupted; the runs so far are in {work}', file=sys.stderr)
        return 130


if __name__ == '__main__':
    raise SystemExit(main())
