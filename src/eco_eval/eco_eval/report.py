"""report.json, report.md (paper-style row) and CSV, for one run or a combined table."""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from eco_common.formatting import format_value

from eco_eval.evaluate import CONVENTIONS, RunReport
from eco_eval.metrics import DIRECTION, joined_flags

COLUMNS = ('run', 'kind', 'convention', 'U(J)', 'U(J^B)', 'U(J*)', 'RMSE_s', 'R', 'G',
           'ill_conditioned', 'RMSE_v', 'E', 'E^B', 'T_pass', 'T_pass^B', 'stops', 'stops^B',
           'w1', 'w2', 'window_m', 'delta_s', 'plan_p95_5s_m', 'fallback_plans')


def _num(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def report_dict(r: RunReport) -> dict:
    return {
        'run': r.run,
        'kind': r.kind,
        'kind_reason': r.kind_reason,
        'convention': r.convention,
        'direction': DIRECTION,
        'indicators': {i.name: {'value': _num(i.value), 'reason': i.reason, 'cause': i.cause,
                                'ill_conditioned': i.ill_conditioned,
                                'fallback_plans': i.fallback_plans}
                       for i in r.indicators},
        'utility': {'executed': r.executed.utility, 'benchmark': r.benchmark.utility,
                    'stitched_plan': r.stitched.utility},
        'executed': r.executed.as_dict(),
        'benchmark': {**r.benchmark.as_dict(), 'source': r.benchmark_source},
        'stitched_plan': r.stitched.as_dict(),
        'tracking': {'rmse_s': _num(r.tracking.rmse_s), 'rmse_v': _num(r.tracking.rmse_v),
                     'max_abs_e_s': _num(r.tracking.max_abs_e_s),
                     'samples': int(len(r.tracking.t))},
        'config': {**r.config.as_dict(), 'delta_median_s': _num(r.stitched.delta_median),
                   'evaluation_window': {
                       't0': r.executed.t_start, 't_end': r.executed.t_end,
                       's_start': r.config.s_start, 's_end': r.config.s_end,
                       'definition': 't0 when the executed s crosses s_start; every '
                                     'trajectory is cut by distance at s_start and s_end'}},
        'spat_revisions': r.spat_revisions,
        'n_plans': r.n_plans,
        'plan_consistency': _consistency_dict(r),
        'planner_status': r.planner_status,
        # the vehicle ahead: collisions, the minimum gap and time gap (eco_common.gap_judge)
        'lead': None if r.gaps is None else r.gaps.as_dict(),
        'notes': r.notes,
    }


def _consistency_dict(r: RunReport) -> dict | None:
    if r.consistency is None:
        return None
    return {k: _num(v) if isinstance(v, float) else v for k, v in r.consistency.as_dict().items()}


def table_row(r: RunReport) -> dict:
    ind = {i.name: _num(i.value) for i in r.indicators}
    flagged = joined_flags(r.indicators, 'ill_conditioned')
    not_alone = joined_flags(r.indicators, 'fallback_plans')
    return {
        'run': r.run, 'kind': r.kind, 'convention': r.convention, 'U(J)': r.executed.utility,
        'U(J^B)': r.benchmark.utility,
        'U(J*)': r.stitched.utility, 'RMSE_s': _num(r.tracking.rmse_s), 'R': ind.get('R'),
        'G': ind.get('G'), 'ill_conditioned': flagged, 'RMSE_v': _num(r.tracking.rmse_v),
        'E': r.executed.energy,
        'E^B': r.benchmark.energy, 'T_pass': r.executed.t_pass,
        'T_pass^B': r.benchmark.t_pass, 'stops': r.executed.stops,
        'stops^B': r.benchmark.stops, 'w1': r.config.weights.w_time,
        'w2': r.config.weights.w_fuel, 'window_m': f'{r.config.s_start:g}-{r.config.s_end:g}',
        'delta_s': _num(r.stitched.delta_median),
        'plan_p95_5s_m': _num(r.consistency.p95_m) if r.consistency else None,
        'fallback_plans': not_alone,
    }


def markdown_table(reports: list[RunReport]) -> str:
    head = ('| run | kind | U(J) | U(J^B) | U(J*) | RMSE (m) | R/G | RMSE v (m/s) | E | T_pass (s) '
            '| stops |')
    rule = '|' + '|'.join(['---'] * 11) + '|'
    lines = [head, rule]
    for r in reports:
        row = table_row(r)
        rg = ' / '.join(i.text() for i in r.indicators)
        lines.append('| ' + ' | '.join([
            Path(r.run).name or r.run, r.kind, format_value(row['U(J)']), format_value(row['U(J^B)']),
            format_value(row['U(J*)']), format_value(row['RMSE_s']), rg, format_value(row['RMSE_v']), format_value(row['E']),
            format_value(row['T_pass']), str(row['stops'])]) + ' |')
    return '\n'.join(lines) + '\n'


def conventions_note(reports: list[RunReport]) -> str:
    """The sentence every table carries: the convention(s) used and how R and G read."""
    used = sorted({r.convention for r in reports})
    described = '; '.join(f'`{name}`: {CONVENTIONS[name.split(" ")[0]].description}'
                          for name in used)
    return f'Convention {described}. R and G: {DIRECTION}.\n'


def markdown_report(r: RunReport) -> str:
    d = report_dict(r)
    cfg = d['config']
    lines = [f'# Evaluation of {r.run}', '', markdown_table([r]), conventions_note([r]),
             '## What was used', '',
             f'- evaluation convention: {r.convention}',
             f'- indicator: {r.kind} ({r.kind_reason}); {DIRECTION}',
             f'- weights: w1 = {cfg["weights"]["w1"]}, w2 = {cfg["weights"]["w2"]}',
             '- fuel coefficients: ' + ', '.join(f'{k} = {v}' for k, v in
                                                 cfg['fuel_coefficients'].items()),
             f'- evaluation window: s from {r.config.s_start:g} m to {r.config.s_end:g} m '
             f'(t0 = {r.executed.t_start:.3f} s, end = {r.executed.t_end:.3f} s); every '
             'trajectory cut by distance',
             f'- δ (median planning period): {format_value(_num(r.stitched.delta_median))} s; '
             f'{len(r.stitched.segments)} plan segments of {r.n_plans} plans',
             f'- J^B: {r.benchmark_source}',
             f'- SPaT revisions in the window: {r.spat_revisions}',
             '- planner status: ' + (', '.join(f'{k} = {v}' for k, v in r.planner_status.items())
                                     or 'none recorded'),
             '', '## Figures', '',
             '| | executed J | benchmark J^B | stitched plan |', '|---|---|---|---|',
             f'| T_pass (s) | {format_value(r.executed.t_pass)} | {format_value(r.benchmark.t_pass)} | '
             f'{format_value(r.stitched.duration)} |',
             f'| E | {format_value(r.executed.energy)} | {format_value(r.benchmark.energy)} | '
             f'{format_value(r.stitched.energy)} |',
             f'| U | {format_value(r.executed.utility)} | {format_value(r.benchmark.utility)} | '
             f'{format_value(r.stitched.utility)} |',
             f'| stops | {r.executed.stops} | {r.benchmark.stops} | |',
             '', f'Tracking: position RMSE {format_value(_num(r.tracking.rmse_s))} m, speed RMSE '
             f'{format_value(_num(r.tracking.rmse_v))} m/s, max |e_s| '
             f'{format_value(_num(r.tracking.max_abs_e_s))} m over {len(r.tracking.t)} samples.', '']
    c = r.consistency
    if c is not None and c.n:
        lines += [f'Plan consistency: {c.n} plans made after t0 with no SPaT revision change '
                  f'in the next {c.horizon_s:g} s predict the executed position '
                  f'{c.horizon_s:g} s ahead with p95 error {c.p95_m:.3f} m (max {c.max_m:.3f} m, '
                  f'plan made at t0 + {c.worst_stamp - r.executed.t_start:.1f} s).', '']
    g = r.gaps
    if g is not None:
        lines += [f'Vehicle ahead: {g.collisions} collision step(s); minimum gap '
                  f'{format_value(_num(g.min_gap_m))} m, minimum time gap '
                  f'{format_value(_num(g.min_time_gap_s))} s (floor {g.as_dict()["floor_time_gap_s"]} '
                  f's); {g.cut_ins} cut-in(s), longest restore {g.longest_restore_s:.2f} s; '
                  f'{g.floor_violations} step(s) below the floor outside a cut-in.', '']
    for i in r.indicators:
        if i.value is None:
            lines.append(f'{i.name} undefined: {i.reason}')
        elif i.ill_conditioned:
            lines.append(f'{i.name} is ill-conditioned (METHOD.md, "Conditioning"): '
                         f'{i.ill_conditioned}.')
        if i.value is not None and i.fallback_plans:
            lines.append(f'{i.name} is not the planner\'s alone (METHOD.md, "Whose plans"): '
                         f'{i.fallback_plans}.')
    if r.notes:
        lines += ['## Notes', ''] + [f'- {n}' for n in r.notes]
    return '\n'.join(lines) + '\n'


def csv_text(reports: list[RunReport]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(COLUMNS))
    writer.writeheader()
    for r in reports:
        row = table_row(r)
        writer.writerow({k: ('' if row[k] is None else row[k]) for k in COLUMNS})
    return out.getvalue()


def write_run_report(r: RunReport, out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / 'report.json', out_dir / 'report.md', out_dir / 'report.csv']
    paths[0].write_text(json.dumps(report_dict(r), indent=2) + '\n')
    paths[1].write_text(markdown_report(r))
    paths[2].write_text(csv_text([r]))
    return paths


def write_combined(reports: list[RunReport], out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / 'combined.json', out_dir / 'combined.md', out_dir / 'combined.csv']
    paths[0].write_text(json.dumps([report_dict(r) for r in reports], indent=2) + '\n')
    paths[1].write_text('# Combined evaluation\n\n' + markdown_table(reports) + '\n'
                        + conventions_note(reports))
    paths[2].write_text(csv_text(reports))
    return paths
