"""The combined table and comparison plots of a campaign (METHOD.md layout).

Rows are (test, planner, seed); columns U(J), U(J^B), U(J*), RMSE and R or G, read from each
run's report.json. Below them, per (test, planner) cell: mean, spread and 95 % CI over the
repeats and the planner differences, with the sweep's tables (eco_bringup.sim.sweep) and
an indicator-with-interval plot per planner (compare_indicator_ci.png). eco-eval is also run over all run directories so its own combined
table sits beside ours (logs/eco-eval-combined.log records how it went).
"""
from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

from eco_common.formatting import format_value
from eco_control_pkg.envelope import COUNT_KEYS
from eco_eval.metrics import joined_flags

# Where eco-eval's report.json keeps each column (eco_eval owns the format).
COLUMNS = {
    'U(J)': ('utility', 'executed'),
    'U(J^B)': ('utility', 'benchmark'),
    'U(J*)': ('utility', 'stitched_plan'),
    'RMSE': ('tracking', 'rmse_s'),
    'stops': ('executed', 'stops'),
    'R': ('indicators', 'R', 'value'),
    'G': ('indicators', 'G', 'value'),
}


def _get(report: dict, path: tuple[str, ...]):
    cur = report
    for key in path:
        if not isinstance(cur, dict) or key not in cur:
            return None
        cur = cur[key]
    if isinstance(cur, bool) or not isinstance(cur, (int, float)):
        return None
    return float(cur)


def metrics(report: dict) -> dict[str, float | None]:
    return {col: _get(report, path) for col, path in COLUMNS.items()}


def undefined_reasons(report: dict, ind_cols: list[str]) -> str:
    """Why eco-eval left the run's indicator undefined ('' when the report does not say,
    so the run did not complete): the indicators it wrote with no value and a reason."""
    entries = report.get('indicators')
    if not isinstance(entries, dict):
        return ''
    reasons = []
    for col in ind_cols:
        entry = entries.get(col)
        if not isinstance(entry, dict):
            return ''
        if entry.get('value') is None:
            if not entry.get('reason'):
                return ''
            reasons.append(f'{col} undefined: {entry["reason"]}')
    return '; '.join(reasons)


def write_campaign_report(defn, runs, state, camp_dir: Path) -> list[str]:
    """Write summary.md/.csv/.json and plots; return the runs that did not complete. A run
    that completed with an undefined indicator is a result (the plans promised no gain):
    it is named on stderr and in summary.json's `undefined`, not a failure."""
    indicator = {'resilience': 'G', 'robustness': 'R', 'both': 'both'}[defn.kind]
    ind_cols = ['R', 'G'] if indicator == 'both' else [indicator]
    cols = ['U(J)', 'U(J^B)', 'U(J*)', 'RMSE', *ind_cols]
    rows = []
    failures, undefined = [], []
    for run in runs:
        entry = state.data['runs'].get(run.id, {})
        run_dir = Path(entry.get('run_dir', camp_dir / 'runs' / run.id))
        report_path = run_dir / 'report.json'
        try:
            report = json.loads(report_path.read_text())
        except (OSError, ValueError):
            report = {}
        values = metrics(report)
        status = entry.get('status', 'pending')
        if status != 'done':
            failures.append(f'{run.id} ({status}'
                            + (f', exit {entry["exit_code"]}' if 'exit_code' in entry else '')
                            + ')')
        elif any(values[c] is None for c in ind_cols):
            why = undefined_reasons(report, ind_cols)
            if why:  # a result, as eco-run and the lockstep sweep take it (METHOD.md)
                undefined.append(f'{run.id} ({why})')
            else:
                failures.append(f'{run.id} (report has no {"/".join(ind_cols)})')
        rows.append({'run': run.id, 'test': run.test.label, 'planner': run.planner,
                     'seed': getattr(run, 'seed', defn.seed), 'status': status, **values,
                     'kind': report.get('kind'),
                     'ill_conditioned': _indicator_flags(report, 'ill_conditioned'),
                     'fallback_plans': _indicator_flags(report, 'fallback_plans'),
                     'convention': report.get('convention', ''), 'run_dir': str(run_dir),
                     **_crossing(run_dir)})
    from eco_bringup.sim import sweep as S
    seeds = sorted({r['seed'] for r in rows})
    conventions = sorted({r['convention'] for r in rows if r['convention']}) or ['bench']
    lines = [f'# Campaign {defn.name}', '', defn.description, '',
             f'Indicator: {indicator}; base card {defn.base_card.name}; seeds {seeds}; '
             f'disturbance {defn.disturbance or "per test"}. Rows not "done" come from a run '
             'that failed (see state.json for the cause); their figures cover the recorded '
             'part only and are left out of the plots and statistics.', '',
             '| test | planner | seed | ' + ' | '.join(cols) + ' | status |',
             '|---|---|---|' + '---:|' * len(cols) + '---|']
    for row in rows:
        lines.append(f'| {row["test"]} | {row["planner"]} | {row["seed"]} | '
                     + ' | '.join(format_value(row[c], 3) for c in cols) + f' | {row["status"]} |')
    done = [_stat_row(r) for r in rows if r['status'] == 'done']
    plots = comparison_plots(rows, ind_cols, camp_dir)
    if done:
        cells = S.aggregate(done, 'test')
        diffs = S.differences(done)
        lines += ['', '## Uncertainty over the repeats', '',
                  S.method_text(', '.join(conventions)), '', S.cell_table(cells)]
        if diffs:
            lines += [S.difference_table(diffs, 'test')]
        lines += [S.resolution_text(cells, diffs)]
        (camp_dir / 'cells.csv').write_text(S.csv_text(cells, S.cell_columns(cells)))
        plots.append(S.plot_indicators(cells, done, camp_dir / 'compare_indicator_ci.png'))
    if plots:
        lines += ['', 'Plots: ' + ', '.join(p.name for p in plots)]
    combined = run_eco_eval_combined(defn, rows, camp_dir)
    if combined:
        lines += ['', combined]
    (camp_dir / 'summary.md').write_text('\n'.join(lines) + '\n')
    with open(camp_dir / 'summary.csv', 'w', newline='') as fh:
        writer = csv.DictWriter(fh, fieldnames=['run', 'test', 'planner', 'seed', 'status',
                                                *COLUMNS, 'ill_conditioned', 'fallback_plans',
                                                'run_dir'],
                                extrasaction='ignore')
        writer.writeheader()
        writer.writerows(rows)
    (camp_dir / 'summary.json').write_text(json.dumps(
        {'campaign': defn.name, 'kind': defn.kind, 'rows': rows, 'incomplete': failures,
         'undefined': undefined}, indent=2))
    print('\n'.join(lines[6:]))
    for note in undefined:
        print(f'eco-campaign: note: {note}', file=sys.stderr)
    return failures


def _indicator_flags(report: dict, key: str) -> str:
    """A report.json's reasons under `key` ('ill_conditioned', 'fallback_plans': METHOD.md
    "Conditioning", "Whose plans") over its indicators, joined (eco_eval.metrics)."""
    indicators = report.get('indicators')
    if not isinstance(indicators, dict):
        return ''
    return joined_flags(indicators, key, named=False)  # a non-mapping value gives no reason


def _stat_row(row: dict) -> dict:
    """A campaign row in the sweep's row form (what S.aggregate reads)."""
    return {'test': row['test'], 'planner': row['planner'], 'value': None, 'seed': row['seed'],
            'kind': row['kind'] or '', 'R': row['R'], 'G': row['G'], 'U(J)': row['U(J)'],
            'U(J^B)': row['U(J^B)'], 'U(J*)': row['U(J*)'], 'RMSE_s': row['RMSE'],
            'ill_conditioned': row['ill_conditioned'],
            'fallback_plans': row.get('fallback_plans'),
            'crossing_state': row.get('crossing_state'),
            'crossing_margin_s': row.get('crossing_margin_s'), 'plan_p95_5s_m': None,
            'stops': row.get('stops'), **{k: row.get(k) for k in ('v_over', *COUNT_KEYS)}}


def _crossing(run_dir: Path) -> dict:
    """The supervisor's stop-line verdict of a full-graph run and its envelope figures
    (eco-run.json)."""
    from eco_bringup.outcome import read_run_summary
    summary = read_run_summary(run_dir)
    envelope = summary.get('envelope') or {}
    return {'crossing_state': summary.get('stop_line_crossing_state') or None,
            'crossing_margin_s': summary.get('stop_line_crossing_after_green_onset_s'),
            **{k: envelope.get(k) for k in ('v_over', *COUNT_KEYS)}}


def comparison_plots(rows, ind_cols, camp_dir: Path) -> list[Path]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    tests = list(dict.fromkeys(r['test'] for r in rows))
    planners = list(dict.fromkeys(r['planner'] for r in rows))
    out = []
    width = 0.8 / max(len(planners), 1)
    for metric_group, name in ((ind_cols, 'indicator'), (['U(J)', 'U(J^B)', 'U(J*)'],
                                                         'utility'), (['RMSE'], 'rmse')):
        fig, axes = plt.subplots(1, len(metric_group), figsize=(5 * len(metric_group), 3.6),
                                 squeeze=False)
        for ax, col in zip(axes[0], metric_group, strict=True):
            for i, planner in enumerate(planners):
                # Only completed runs: a failed run's report covers a cut-short drive.
                vals = [next((r[col] for r in rows if r['test'] == t and r['planner'] ==
                              planner and r[col] is not None and r['status'] == 'done'),
                             math.nan) for t in tests]
                ax.bar([x + i * width for x in range(len(tests))], vals, width, label=planner)
            if col in ('R', 'G'):
                ax.axhline(1.0, color='k', lw=0.8, ls='--')
            ax.set_xticks([x + width * (len(planners) - 1) / 2 for x in range(len(tests))])
            ax.set_xticklabels(tests, rotation=15, fontsize=8)
            ax.set_title(col)
            ax.grid(axis='y', alpha=0.3)
        axes[0][0].legend(fontsize=8)
        fig.tight_layout()
        path = camp_dir / f'compare_{name}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out.append(path)
    return out


def run_eco_eval_combined(defn, rows, camp_dir: Path) -> str:
    """eco-eval over all completed runs (its combined table), logged; '' if unavailable."""
    exe = shutil.which('eco-eval')
    dirs = [r['run_dir'] for r in rows if r['status'] == 'done']
    if exe is None or not dirs:
        return ''
    out_dir = camp_dir / 'eco-eval'
    out_dir.mkdir(exist_ok=True)
    argv = [exe, *dirs, '--kind', defn.kind, '--out', str(out_dir)]
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=900)
    except subprocess.TimeoutExpired:
        return ''
    (camp_dir / 'eco-eval-combined.log').write_text(
        f'$ {" ".join(argv)}\n{proc.stdout}\n{proc.stderr}')
    if proc.returncode != 0:
        return f'(eco-eval combined table failed, exit {proc.returncode}; see eco-eval-combined.log)'
    return f'eco-eval combined output: {out_dir}'
