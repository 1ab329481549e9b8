"""Monte-Carlo sweeps of lockstep runs: jobs, one row per run, statistics per cell, files.

A cell is (planner, value of the swept parameter); each cell is run once per seed. METHOD.md
reads R and G as random variables, so a cell is summarised by E[R or G], its standard
deviation and the 5/50/95 % percentiles, beside the means of U(J), U(J^B), U(J*) and RMSE.
A job is a plain dict card, so it pickles to a worker and a row depends only on its card
(and so on its seed): the same sweep gives the same rows in any worker count or order.
"""
from __future__ import annotations

import copy
import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from eval_recorder.report import format_value

# The robustness ladder of docs/packages/eco_bringup.md (internal disturbances).
DISTURBANCE_PRESETS: dict[str, dict[str, float]] = {
    'none': {},
    'light': {'actuator_delay_s': 0.1, 'speed_noise': 0.02, 'accel_noise': 0.05},
    'medium': {'actuator_delay_s': 0.2, 'actuator_lag_s': 0.3, 'gain_error': -0.05,
               'speed_noise': 0.05, 'accel_noise': 0.1},
    'heavy': {'actuator_delay_s': 0.3, 'actuator_lag_s': 0.6, 'gain_error': -0.10,
              'speed_noise': 0.1, 'accel_noise': 0.2, 'accel_bias': -0.05, 'grade_pct': 1.0},
}

ROW_COLUMNS = ('planner', 'parameter', 'value', 'seed', 'kind', 'R', 'G', 'U(J)', 'U(J^B)',
               'U(J*)', 'RMSE_s', 'RMSE_v', 'E', 'T_pass', 'stops', 'crossing_state',
               'crossing_margin_s', 'end_reason', 'fallbacks', 'sim_time_s', 'wall_time_s', 'error')
CELL_COLUMNS = ('planner', 'parameter', 'value', 'indicator', 'n', 'n_defined', 'mean', 'std',
                'p5', 'p50', 'p95', 'U(J)', 'U(J^B)', 'U(J*)', 'RMSE_s', 'on_green', 'min_margin_s')


@dataclass(frozen=True)
class SweepAxis:
    """The one swept card parameter: a dotted card path and its values."""
    path: str
    values: tuple[Any, ...]
    label: str = ''

    @property
    def name(self) -> str:
        return self.label or self.path


@dataclass(frozen=True)
class SweepJob:
    index: int
    planner: str
    value: Any          # None when there is no swept parameter
    seed: int
    card: dict


def build_jobs(base_card: dict, planners: list[str], axis: SweepAxis | None,
               seeds: list[int]) -> list[SweepJob]:
    """Every (planner, value, seed) as a card: the base, the planner, the value, the seed."""
    from eval_recorder.lockstep_card import set_path

    values: tuple[Any, ...] = axis.values if axis is not None else (None,)
    jobs = []
    for planner in planners:
        for value in values:
            for seed in seeds:
                card = copy.deepcopy(base_card)
                set_path(card, 'planner.plugin', planner)
                set_path(card, 'run.seed', int(seed))
                if axis is not None:
                    set_path(card, axis.path, value)
                jobs.append(SweepJob(len(jobs), planner, value, int(seed), card))
    return jobs


def run_job(job: SweepJob) -> tuple[int, dict]:
    """One lockstep run -> one row (a failure is a row with the error, not an exception)."""
    from eval_recorder.lockstep import LockstepConfig, run_lockstep

    row: dict[str, Any] = {k: None for k in ROW_COLUMNS}
    row.update(planner=job.planner, value=job.value, seed=job.seed, error='')
    try:
        result = run_lockstep(LockstepConfig.from_card(job.card))
    except Exception as err:  # noqa: BLE001 - one broken run must not end the sweep
        row['error'] = f'{type(err).__name__}: {err}'
        return job.index, row
    row.update(crossing_state=result.crossing.state,
               crossing_margin_s=_finite(result.crossing.margin_s), end_reason=result.end_reason,
               sim_time_s=round(result.sim_time_s, 3), wall_time_s=round(result.wall_time_s, 3),
               fallbacks=sum(1 for _t, st in result.planner_status if st['fallback'] == 'true'),
               error=result.evaluation_error)
    rep = result.report
    if rep is not None:
        ind = {i.name: i.value for i in rep.indicators}
        row.update(kind=rep.kind, R=ind.get('R'), G=ind.get('G'), E=rep.executed.energy,
                   T_pass=rep.executed.t_pass, stops=rep.executed.stops,
                   RMSE_s=_finite(rep.tracking.rmse_s), RMSE_v=_finite(rep.tracking.rmse_v))
        row['U(J)'] = rep.executed.utility
        row['U(J^B)'] = rep.benchmark.utility
        row['U(J*)'] = rep.stitched.utility
    return job.index, row


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _mean(values: list) -> float | None:
    xs = [v for v in values if v is not None]
    return float(np.mean(xs)) if xs else None


def aggregate(rows: list[dict], parameter: str) -> list[dict]:
    """One row per (planner, value): statistics of R or G over the seeds."""
    cells: dict[tuple, list[dict]] = {}
    for row in rows:
        cells.setdefault((row['planner'], _key(row['value'])), []).append(row)
    out = []
    for (planner, _), group in cells.items():
        kinds = {r['kind'] for r in group if r['kind']}
        name = 'G' if 'G' in ''.join(kinds) else 'R'
        xs = np.array([r[name] for r in group if r[name] is not None], dtype=float)
        stats = {'mean': None, 'std': None, 'p5': None, 'p50': None, 'p95': None}
        if len(xs):
            p5, p50, p95 = np.percentile(xs, [5, 50, 95])
            stats = {'mean': float(xs.mean()), 'std': float(xs.std(ddof=1)) if len(xs) > 1
                     else 0.0, 'p5': float(p5), 'p50': float(p50), 'p95': float(p95)}
        out.append({'planner': planner, 'parameter': parameter, 'value': group[0]['value'],
                    'indicator': name, 'n': len(group), 'n_defined': int(len(xs)), **stats,
                    'U(J)': _mean([r['U(J)'] for r in group]),
                    'U(J^B)': _mean([r['U(J^B)'] for r in group]),
                    'U(J*)': _mean([r['U(J*)'] for r in group]),
                    'RMSE_s': _mean([r['RMSE_s'] for r in group]),
                    'on_green': sum(1 for r in group if r['crossing_state'] == 'green'),
                    'min_margin_s': min((r['crossing_margin_s'] for r in group
                                         if r['crossing_margin_s'] is not None), default=None)})
    return out


def _key(value):
    return json.dumps(value, sort_keys=True, default=str)



def cell_table(cells: list[dict]) -> str:
    head = ('| planner | {p} | n | E[R/G] | std | p5 | p50 | p95 | U(J) | U(J^B) | U(J*) '
            '| RMSE (m) | on green | min margin (s) |')
    param = cells[0]['parameter'] if cells else 'value'
    lines = [head.format(p=param), '|' + '|'.join(['---'] * 14) + '|']
    for c in cells:
        ind = f"E[{c['indicator']}] = {format_value(c['mean'])}"
        lines.append('| ' + ' | '.join([
            c['planner'], format_value(c['value']), f"{c['n_defined']}/{c['n']}", ind, format_value(c['std']),
            format_value(c['p5']), format_value(c['p50']), format_value(c['p95']), format_value(c['U(J)'], 3),
            format_value(c['U(J^B)'], 3), format_value(c['U(J*)'], 3), format_value(c['RMSE_s']),
            f"{c['on_green']}/{c['n']}", format_value(c['min_margin_s'])]) + ' |')
    return '\n'.join(lines) + '\n'


def row_table(rows: list[dict]) -> str:
    cols = ('planner', 'value', 'seed', 'kind', 'U(J)', 'U(J^B)', 'U(J*)', 'RMSE_s', 'R', 'G',
            'crossing_state', 'error')
    lines = ['| ' + ' | '.join(cols) + ' |', '|' + '|'.join(['---'] * len(cols)) + '|']
    for r in rows:
        lines.append('| ' + ' | '.join(format_value(r[c]) for c in cols) + ' |')
    return '\n'.join(lines) + '\n'


def markdown(meta: dict, cells: list[dict], rows: list[dict]) -> str:
    lines = ['# eco-sweep', '',
             f"Lockstep runs: {len(rows)} = {len(meta['planners'])} planner(s) × "
             f"{len(meta['values'])} value(s) of `{meta['parameter']}` × "
             f"{len(meta['seeds'])} seed(s) ({meta['seeds'][0]}…{meta['seeds'][-1]}).",
             f"Disturbance preset: `{meta['disturbance']}`; overrides: "
             f"`{meta['overrides'] or {}}`; wall time {meta['wall_time_s']:.1f} s with "
             f"{meta['workers']} worker(s).", '',
             'Per cell: E, std (n−1), 5/50/95 % percentiles of the indicator over the seeds; '
             'means of U(J), U(J^B), U(J*) and position RMSE; runs that crossed the stop line '
             'on green (ground truth), and the smallest crossing margin: time since the green '
             'began, negative = before the red ended.', '', cell_table(cells), '## Runs', '', row_table(rows)]
    return '\n'.join(lines)


def csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=ROW_COLUMNS, lineterminator='\n')
    writer.writeheader()
    for r in rows:
        writer.writerow({k: '' if r.get(k) is None else r.get(k) for k in ROW_COLUMNS})
    return buf.getvalue()


def plot_indicators(cells: list[dict], rows: list[dict], path: Path) -> Path:
    """Box plot of R/G per planner and value (one box per cell, the seeds as points)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    keys = [(c['planner'], c['value'], c['indicator']) for c in cells]
    data = [[r[name] for r in rows if r['planner'] == planner and _key(r['value']) == _key(value)
             and r[name] is not None] for planner, value, name in keys]
    fig, ax = plt.subplots(figsize=(max(5.0, 0.9 * len(keys) + 2), 4.0))
    positions = list(range(1, len(keys) + 1))
    filled = [(p, d) for p, d in zip(positions, data, strict=True) if d]
    if filled:
        ax.boxplot([d for _p, d in filled], positions=[p for p, _d in filled], widths=0.6,
                   whis=(5, 95), showfliers=False)
        rng = np.random.default_rng(0)  # fixed jitter: the figure is repeatable too
        for p, d in filled:
            ax.plot(p + rng.uniform(-0.15, 0.15, len(d)), d, '.', alpha=0.6, color='#1f77b4')
    ax.set_xticks(positions)
    ax.set_xticklabels([f'{pl}\n{format_value(v, 3)}' for pl, v, _n in keys], fontsize=8)
    names = sorted({n for _p, _v, n in keys})
    ax.set_ylabel(' / '.join(names))
    ax.set_xlabel(cells[0]['parameter'] if cells else '')
    ax.axhline(1.0, color='grey', lw=0.8, ls='--')
    ax.set_title('indicator per planner and cell (box: p5-p95 whiskers, quartiles)')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_outputs(out_dir: Path, meta: dict, rows: list[dict], cells: list[dict]) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / 'sweep.json', out_dir / 'sweep.md', out_dir / 'sweep.csv']
    paths[0].write_text(json.dumps({'meta': meta, 'cells': cells, 'runs': rows}, indent=2,
                                   default=str) + '\n')
    paths[1].write_text(markdown(meta, cells, rows))
    paths[2].write_text(csv_text(rows))
    paths.append(plot_indicators(cells, rows, out_dir / 'sweep_indicators.png'))
    return paths
