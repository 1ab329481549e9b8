"""eco-eval RUN [RUN ...]: offline R/G evaluation of recorded runs, with tables and plots.

Each RUN is a run directory or an .mcap file. The report (report.json/.md/.csv and PNG
plots) goes into the run directory (or --out/<run name> with --out). Several runs also
give combined.{json,md,csv} in --out (default: the current directory). Exit code 1 when a
run cannot be evaluated (the reason is printed), 2 on bad options.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from eco_bag.bag_reader import RunLoadError, load_run
from eco_common.fuel import FuelModel

from eco_eval import report as rep
from eco_eval.evaluate import CONVENTIONS, DEFAULT_CONVENTION, KINDS, EvalOptions, evaluate_run
from eco_eval.metrics import EvaluationError


def _fuel(text: str) -> FuelModel:
    try:
        values = [float(x) for x in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: five comma-separated numbers '
                                         'alpha,beta,gamma,theta,eta') from None
    if len(values) != 5:
        raise argparse.ArgumentTypeError(f'--fuel-coeffs needs 5 values, got {len(values)}')
    return FuelModel(*values)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='eco-eval', description=__doc__.split('\n')[0])
    p.add_argument('runs', nargs='+', help='run directories or .mcap files')
    p.add_argument('--convention', choices=sorted(CONVENTIONS), default=DEFAULT_CONVENTION,
                   help='evaluation convention (METHOD.md): ' + '; '.join(
                       f'{c.name}: {c.description}' for c in CONVENTIONS.values())
                   + f' (default {DEFAULT_CONVENTION}); --w1/--w2/--end-s override it')
    p.add_argument('--w1', type=float, help='weight of T_pass (default: convention, card, 1)')
    p.add_argument('--w2', type=float, help='weight of the fuel E (default: convention, card, 1)')
    p.add_argument('--fuel-coeffs', type=_fuel, metavar='A,B,G,T,E',
                   help='alpha,beta,gamma,theta,eta (default: METHOD.md, Shi et al. 2022)')
    p.add_argument('--end-s', type=float,
                   help='end point of the window (m; default: card stop_line + exit_distance, '
                        'else 190)')
    p.add_argument('--baseline', help='take J^B from this run\'s executed trajectory instead '
                                      'of regenerating it with stop_and_go')
    p.add_argument('--kind', choices=KINDS, default='auto',
                   help='R (robustness), G (resilience), both, or auto: the card\'s run.kind, '
                        'else G when the SPaT revision changed during the run, else R')
    p.add_argument('--out', help='output directory (default: each run\'s own directory)')
    p.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    p.add_argument('--allow-truncated', action='store_true',
                   help='evaluate the readable chunks of a bag whose recorder was killed')
    return p


def main(args=None) -> int:
    ns = build_parser().parse_args(args)
    started = time.perf_counter()
    baseline = None
    try:
        if ns.baseline:
            baseline = load_run(ns.baseline, ns.allow_truncated)
    except RunLoadError as err:
        print(f'eco-eval: baseline: {err}', file=sys.stderr)
        return 1
    options = EvalOptions(w1=ns.w1, w2=ns.w2, fuel=ns.fuel_coeffs, end_s=ns.end_s,
                          kind=ns.kind, baseline=baseline, convention=ns.convention)
    reports = []
    failed = 0
    out_root = Path(ns.out) if ns.out else None
    for run_path in ns.runs:
        try:
            run = load_run(run_path, ns.allow_truncated)
            result = evaluate_run(run, options)
        except (RunLoadError, EvaluationError) as err:
            print(f'eco-eval: {err}', file=sys.stderr)
            failed += 1
            continue
        path = Path(run_path)
        run_dir = path if path.is_dir() else path.parent
        out_dir = out_root / (run_dir.name or 'run') if out_root else run_dir
        written = rep.write_run_report(result, out_dir)
        if not ns.no_plots:
            from eco_eval.plots import write_plots
            written += write_plots(result, out_dir)
        reports.append(result)
        print(f'{run_path}: ' + ', '.join(i.text() for i in result.indicators)
              + f' -> {out_dir}')
    if len(reports) > 1:
        rep.write_combined(reports, out_root or Path('.'))
    if reports:
        print()
        print(rep.markdown_table(reports), end='')
        print(rep.conventions_note(reports), end='')
    print(f'eco-eval: {len(reports)} run(s) evaluated, {failed} failed, '
          f'{time.perf_counter() - started:.2f} s')
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
