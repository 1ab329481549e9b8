"""python -m eco_bringup.container_check RUN_DIR: what a run made elsewhere (in containers)
must be on this host: a PASS, eco-run's files and summary in eco-run's form, a bag this
host reads, and a report this host's eco-eval computes again to the same figures.

`make container-demo` ends with it. One line per finding; exit 0 when all hold.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from eco_bringup.card import CardError, load_card
from eco_bringup.outcome import RUN_SUMMARY, Exit, Outcome
from eco_bringup.run_cli import REQUIRED_TOPICS, RunResult, eco_eval_command, run_summary

# what every eco-run leaves in its run directory (plots come with the report)
RUN_FILES = ('card.yaml', RUN_SUMMARY, 'run.mcap', 'can.log', 'monitor.json', 'report.json',
             'report.md', 'report.csv', 'metadata.yaml', 'params', 'logs')
REL_TOL = 1e-9


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return a is not None and b is not None and math.isclose(a, b, rel_tol=REL_TOL,
                                                                   abs_tol=1e-12)
    return a == b


def check(run_dir: Path) -> list[str]:
    from eco_bag.bag_check import check_mcap

    from eco_bringup.campaign_report import metrics
    problems = [f'{name} is missing' for name in RUN_FILES if not (run_dir / name).exists()]
    if problems:
        return problems
    try:
        card = load_card(run_dir / 'card.yaml')
    except CardError as err:
        return [f'card.yaml: {err}']
    summary = json.loads((run_dir / RUN_SUMMARY).read_text())
    form = set(run_summary(RunResult(Outcome(Exit.PASS, ''), run_dir), card))
    if set(summary) != form:
        problems.append(f'{RUN_SUMMARY} is not in eco-run\'s form: missing '
                        f'{sorted(form - set(summary))}, extra {sorted(set(summary) - form)}')
    if summary.get('outcome') != Exit.PASS.name:
        problems.append(f'the run did not pass: {summary.get("outcome")}: {summary.get("cause")}')
    bag = check_mcap(run_dir / 'run.mcap', REQUIRED_TOPICS)
    if not bag.ok:
        problems.append(f'run.mcap: {"; ".join(bag.problems)}')
    out = run_dir / 'host-eval'  # eco-eval writes into out/<run name>/
    proc = subprocess.run(eco_eval_command(card, run_dir, '--out', str(out), '--no-plots'),
                          capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ['no output'])[-1]
        return [*problems, f'eco-eval on this host failed (exit {proc.returncode}): {last}']
    theirs = metrics(json.loads((run_dir / 'report.json').read_text()))
    ours = metrics(json.loads((out / run_dir.name / 'report.json').read_text()))
    differ = {k: (theirs[k], ours[k]) for k in theirs if not _same(theirs[k], ours[k])}
    if differ:
        problems.append(f'this host\'s eco-eval differs from the container\'s: {differ}')
    return problems


def main(args=None) -> int:
    argv = sys.argv[1:] if args is None else args
    if len(argv) != 1:
        print('usage: python -m eco_bringup.container_check RUN_DIR', file=sys.stderr)
        return 2
    run_dir = Path(argv[0])
    if not (run_dir / RUN_SUMMARY).is_file():
        print(f'container_check: no {RUN_SUMMARY} in {run_dir}', file=sys.stderr)
        return 1
    problems = check(run_dir)
    for problem in problems:
        print(f'container_check: {problem}', file=sys.stderr)
    if problems:
        return 1
    print(f'container_check: {run_dir}: PASS, eco-run\'s files and form, the bag reads here, '
          'and this host\'s eco-eval gives the same report')
    return 0


if __name__ == '__main__':
    sys.exit(main())
