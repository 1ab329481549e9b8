"""Monte-Carlo sweeps of lockstep runs: jobs, one row per run, statistics per cell, files.

A cell is (test, planner, value of the swept parameter); each cell is run once per seed.
METHOD.md reads R and G as random variables, so a cell is summarised by the mean, spread
and 95 % bootstrap CI (eco_bringup.sim.stats) of R or G, U(J), U(J^B), U(J*) and RMSE,
with the 5/50/95 % percentiles of the indicator; the indicator is *unresolved* against 1
where its interval contains 1, and two planners' difference where its interval contains 0.
A job is a plain dict card, so it pickles to a worker and a row depends only on its card
(and so on its seed): the same sweep gives the same rows in any backend, worker count or
order. The rows hold no wall time for that reason (it is in the meta).
"""
from __future__ import annotations

import csv
import hashlib
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from eco_common.formatting import format_value
from eco_control_pkg.envelope import COUNT_KEYS
from eco_eval.metrics import CONDITION_STD_FACTOR, DIRECTION, joined_flags
from eco_planner_pkg.status import CAUSE_DEADLINE, fallback_cause

from eco_bringup.card import Card, select_planner
from eco_bringup.lifecycle import END_TIMEOUT
from eco_bringup.schema import set_path
from eco_bringup.sim import stats

ROW_COLUMNS = ('job', 'test', 'planner', 'parameter', 'value', 'seed', 'kind', 'R', 'G',
               'undefined_cause', 'ill_conditioned', 'U(J)', 'U(J^B)', 'U(J*)', 'RMSE_s', 'RMSE_v', 'E',
               'T_pass', 'stops', 'plan_p95_5s_m', 'crossing_state', 'crossing_margin_s',
               'end_reason', 'fallbacks', 'deadline_fallbacks', 'fallback_plans',
               'latency_model', 'v_peak',
               'v_over', *COUNT_KEYS, 'realised_extension_s', 'collisions', 'min_gap_m',
               'min_time_gap_s', 'cut_ins', 'floor_violations', 'unrestored_cut_ins',
               'longest_restore_s', 'lead_reports', 'sim_time_s', 'error')
# the columns summarised with mean, std and CI in every cell
SUMMARISED = ('U(J)', 'U(J^B)', 'U(J*)', 'RMSE_s')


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
    test: str = ''      # a campaign test id ('' in a sweep)
    parameter: str = '(none)'

    @property
    def key(self) -> str:
        """The job's identity for resume: its card (which holds the planner and seed)."""
        text = json.dumps([self.test, self.card], sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_jobs(base_card: dict, planners: list[str], axis: SweepAxis | None,
               seeds: list[int], test: str = '') -> list[SweepJob]:
    """Every (planner, value, seed) as a card: the base, the planner, the value, the seed."""
    values: tuple[Any, ...] = axis.values if axis is not None else (None,)
    parameter = axis.name if axis is not None else '(none)'
    jobs = []
    for planner in planners:
        for value in values:
            for seed in seeds:
                card = select_planner(base_card, planner)
                set_path(card, 'run.seed', int(seed), Card)
                if axis is not None:
                    set_path(card, axis.path, value, Card)
                jobs.append(SweepJob(len(jobs), planner, value, int(seed), card, test,
                                     parameter))
    return jobs


def run_job(job: SweepJob) -> tuple[int, dict]:
    """One lockstep run -> one row (a failure is a row with the error, not an exception)."""
    from eco_bringup.sim.lockstep import LockstepConfig, run_lockstep

    row: dict[str, Any] = {k: None for k in ROW_COLUMNS}
    row.update(job=job.key, test=job.test, planner=job.planner, parameter=job.parameter,
               value=job.value, seed=job.seed, error='', ill_conditioned='')
    try:
        result = run_lockstep(LockstepConfig.from_card(job.card))
    except Exception as err:  # noqa: BLE001 - one broken run must not end the sweep
        row['error'] = f'{type(err).__name__}: {err}'
        return job.index, row
    row.update(crossing_state=result.crossing.state,
               crossing_margin_s=_finite(result.crossing.margin_s), end_reason=result.end_reason,
               sim_time_s=round(result.sim_time_s, 3),
               fallbacks=sum(1 for _t, st in result.planner_status if st['fallback'] == 'true'),
               deadline_fallbacks=sum(1 for _t, st in result.planner_status
                                      if fallback_cause(st['status']) == CAUSE_DEADLINE),
               latency_model=result.latency_model,
               realised_extension_s=_finite(result.realised_extension_s),
               v_peak=round(result.v_peak, 3), v_over=round(result.v_over, 3),
               **result.envelope, **gap_columns(result.gaps), error=result.evaluation_error)
    rep = result.report
    if rep is not None:
        ind = {i.name: i.value for i in rep.indicators}
        row.update(kind=rep.kind, R=ind.get('R'), G=ind.get('G'), E=rep.executed.energy,
                   undefined_cause='; '.join(dict.fromkeys(
                       i.cause for i in rep.indicators if i.value is None and i.cause)),
                   T_pass=rep.executed.t_pass, stops=rep.executed.stops,
                   RMSE_s=_finite(rep.tracking.rmse_s), RMSE_v=_finite(rep.tracking.rmse_v),
                   ill_conditioned=joined_flags(rep.indicators, 'ill_conditioned',
                                                named=False),
                   # METHOD.md "Whose plans": the indicator is the fallback's as much
                   fallback_plans=joined_flags(rep.indicators, 'fallback_plans', named=False),
                   plan_p95_5s_m=_finite(rep.consistency.p95_m) if rep.consistency else None)
        row['U(J)'] = rep.executed.utility
        row['U(J^B)'] = rep.benchmark.utility
        row['U(J*)'] = rep.stitched.utility
    return job.index, row


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _key(value):
    return json.dumps(value, sort_keys=True, default=str)


def _cell_key(row: dict) -> tuple:
    return row.get('test') or '', row['planner'], _key(row['value'])


def indicator_name(group: list[dict]) -> str:
    """G or R: the kind the evaluation chose, else the indicator the rows have."""
    kinds = ''.join(r['kind'] or '' for r in group)
    if kinds:
        return 'G' if 'G' in kinds else 'R'
    return 'G' if any(r.get('G') is not None for r in group) else 'R'


def invalid_reason(row: dict) -> str:
    """Why a run's figures do not count ('' when they do): a run that crossed the stop
    line on red did not do what the indicators compare, whatever its utility says."""
    return 'crossed on red' if row.get('crossing_state') == 'red' else ''


def run_failure(row: dict) -> str:
    """Why a run fails the sweep ('' when it does not), as eco-run fails the same run in
    the full graph (eco_bringup.outcome): it did not finish or could not be judged (the
    row's error), it crossed on red (RED_LIGHT), it reached the vehicle ahead (COLLISION)
    or its time limit expired before the exit point (TIMEOUT). An undefined indicator
    is a result, not a failure: the plans promised no gain over the benchmark (METHOD.md),
    and eco-run passes that run too."""
    if row['error']:
        return row['error']
    if invalid_reason(row):
        return invalid_reason(row)
    if row.get('collisions'):
        return f"{row['collisions']} collision(s) with the vehicle ahead"
    if row.get('end_reason') == END_TIMEOUT:
        return END_TIMEOUT
    return ''


def _mean(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return float(np.mean(xs)) if xs else None


def gap_columns(gaps) -> dict:
    """The vehicle ahead in a row: the gap judge's verdict (eco_common.gap_judge); the
    minima are None for a run that never had a lead."""
    d = gaps.as_dict()
    return {key: d[key] for key in ('collisions', 'min_gap_m', 'min_time_gap_s', 'cut_ins',
                                    'floor_violations', 'unrestored_cut_ins',
                                    'longest_restore_s', 'lead_reports')}


def _max(xs: list) -> float | None:
    return max((x for x in xs if x is not None), default=None)


def _min(xs: list) -> float | None:
    return min((x for x in xs if x is not None), default=None)


def envelope_columns(group: list[dict]) -> dict:
    """What the runs of a cell did besides the indicator: stops per run, the worst
    overshoot of v_max, the tracker envelope's interventions and dilemma-zone entries."""
    return {'stops_mean': _mean([r.get('stops') for r in group]),
            'stops_max': _max([r.get('stops') for r in group]),
            'v_over_max': _max([r.get('v_over') for r in group]),
            'governor_steps_mean': _mean([r.get('governor_steps') for r in group]),
            'guard_steps_mean': _mean([r.get('guard_steps') for r in group]),
            'dilemma_entries': sum(r.get('dilemma_entries') or 0 for r in group),
            'collisions': sum(r.get('collisions') or 0 for r in group),
            'min_gap_m': _min([r.get('min_gap_m') for r in group]),
            'min_time_gap_s': _min([r.get('min_time_gap_s') for r in group]),
            'cut_ins': sum(r.get('cut_ins') or 0 for r in group),
            'floor_violations': sum(r.get('floor_violations') or 0 for r in group),
            'unrestored_cut_ins': sum(r.get('unrestored_cut_ins') or 0 for r in group),
            'longest_restore_s': _max([r.get('longest_restore_s') for r in group]),
            'gap_steps_mean': _mean([r.get('gap_steps') for r in group]),
            'gap_brake_steps_mean': _mean([r.get('gap_brake_steps') for r in group]),
            'fallbacks_mean': _mean([r.get('fallbacks') for r in group]),
            'deadline_fallbacks_mean': _mean([r.get('deadline_fallbacks') for r in group]),
            'latency_model': ', '.join(sorted({r.get('latency_model') or 'none'
                                               for r in group}))}


def aggregate(rows: list[dict], parameter: str) -> list[dict]:
    """One cell per (test, planner, value): mean, std, 95 % CI of the indicator and of
    U(J), U(J^B), U(J*), RMSE over the valid runs; the verdict against 1; conditioning;
    the invalid runs counted, and the envelope columns over all runs."""
    cells: dict[tuple, list[dict]] = {}
    for row in rows:
        cells.setdefault(_cell_key(row), []).append(row)
    out = []
    for (test, planner, _), every in cells.items():
        group = [r for r in every if not invalid_reason(r)]
        name = indicator_name(every)
        xs = [r[name] for r in group if r[name] is not None]
        summary = stats.summarize(xs)
        levels = np.percentile(xs, [5, 50, 95]) if xs else [None] * 3
        pct = {k: None if v is None else float(v)
               for k, v in zip(('p5', 'p50', 'p95'), levels, strict=True)}
        cell = {'test': test, 'planner': planner, 'parameter': parameter,
                'value': every[0]['value'], 'indicator': name, 'n': len(every),
                'n_defined': len(xs), 'invalid': len(every) - len(group),
                **summary.columns('ind'), **pct,
                'verdict': stats.verdict(summary, 1.0)}
        for col in SUMMARISED:
            cell.update(stats.summarize([r[col] for r in group]).columns(col))
        cell['conditioning'] = cell_conditioning(group)
        cell['fallback_plan_runs'] = sum(1 for r in group if r.get('fallback_plans'))
        cell['on_green'] = sum(1 for r in every if r['crossing_state'] == 'green')
        cell['min_margin_s'] = min((r['crossing_margin_s'] for r in every
                                    if r['crossing_margin_s'] is not None), default=None)
        cell['plan_p95_5s_m_max'] = max((r['plan_p95_5s_m'] for r in every
                                         if r.get('plan_p95_5s_m') is not None), default=None)
        cell.update(envelope_columns(every))
        out.append(cell)
    return out


def cell_conditioning(group: list[dict]) -> str:
    """METHOD.md "Conditioning": with repeats, the mean denominator against
    CONDITION_STD_FACTOR × the repeat std of U(J); one run: the single-run rule. Where each
    run drew its own disturbance (SUMO: the rows carry `realised_extension_s`), U(J) moves
    with the draw and U(J*) with it, so the noise of the numerator is the spread of the
    execution loss U(J) − U(J*) instead."""
    den = [r['U(J*)'] - r['U(J^B)'] for r in group
           if r['U(J*)'] is not None and r['U(J^B)'] is not None]
    drawn = any(r.get('realised_extension_s') is not None for r in group)
    if drawn:
        noise = [r['U(J)'] - r['U(J*)'] for r in group
                 if r['U(J)'] is not None and r['U(J*)'] is not None]
        what = 'the repeat std of U(J) − U(J*) (a drawn disturbance)'
    else:
        noise = [r['U(J)'] for r in group if r['U(J)'] is not None]
        what = 'the repeat std of U(J)'
    if len(den) >= 2 and len(noise) >= 2:
        mean_den = abs(float(np.mean(den)))
        spread = float(np.std(noise, ddof=1))
        if mean_den < CONDITION_STD_FACTOR * spread:
            return (f'mean denominator |Σ U(J*) − U(J^B)| = {mean_den:.3g} is below '
                    f'{CONDITION_STD_FACTOR:g} × {what} ({spread:.3g})')
        return ''
    return next((r['ill_conditioned'] for r in group if r.get('ill_conditioned')), '')


def differences(rows: list[dict]) -> list[dict]:
    """Per (test, value): each planner's indicator minus the first planner's, paired by
    seed, with its 95 % CI and the verdict against 0."""
    by_cell: dict[tuple, dict[str, dict[int, float | None]]] = {}
    names: dict[tuple, str] = {}
    for row in rows:
        test, planner, value = _cell_key(row)
        by_cell.setdefault((test, value), {}).setdefault(planner, {})
    for (test, value), planners in by_cell.items():
        group = [r for r in rows if (r.get('test') or '', _key(r['value'])) == (test, value)]
        name = names[(test, value)] = indicator_name(group)
        for r in group:
            planners[r['planner']][r['seed']] = None if invalid_reason(r) else r[name]
    out = []
    for (test, value), planners in by_cell.items():
        order = list(planners)
        for other in order[1:]:
            diff, pairing = stats.difference(planners[other], planners[order[0]])
            out.append({'test': test, 'value': json.loads(value), 'indicator':
                        names[(test, value)], 'a': other, 'b': order[0], 'pairing': pairing,
                        **diff.columns('diff'), 'n': diff.n,
                        'verdict': stats.verdict(diff, 0.0)})
    return out


def _interval(cell: dict, prefix: str, digits: int = 4) -> str:
    s = stats.Summary(cell.get('n_defined', 0), cell[f'{prefix}_mean'], cell[f'{prefix}_std'],
                      cell[f'{prefix}_ci_low'], cell[f'{prefix}_ci_high'])
    return s.text(digits)


def cell_table(cells: list[dict]) -> str:
    param = cells[0]['parameter'] if cells else 'value'
    tests = any(c['test'] for c in cells)
    values = not tests or any(c['value'] is not None for c in cells)
    head = (['test'] if tests else []) + ['planner'] + ([param] if values else []) + [
        'n', 'R/G: mean ± std [95 % CI]', 'vs 1', 'U(J)', 'U(J^B)',
        'U(J*)', 'RMSE (m)', 'on green', 'min margin (s)', 'stops: mean (max)',
        'v over v_max: max (m/s)', 'governor / guard steps: mean', 'dilemma',
        'fallbacks (deadline): mean', 'conditioning']
    # the vehicle ahead, where a run had one: collisions, the smallest gap and time gap, and
    # the gap layer's steps (time gap / collision brake)
    leads = any(c.get('min_gap_m') is not None for c in cells)
    if leads:
        head += ['collisions', 'min gap (m) / time gap (s)', 'cut-ins (restored by, s)',
                 'gap / brake steps: mean']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '|'.join(['---'] * len(head)) + '|']
    for c in cells:
        ind = (f"{c['indicator']} = {_interval(c, 'ind')}" if c['n_defined']
               else f"{c['indicator']} undefined")
        undefined = c['n'] - c['invalid'] - c['n_defined']
        if undefined and c['n_defined']:
            # e.g. runs whose plans promised no gain over the benchmark (eco_eval.metrics)
            ind += f' ({undefined} of {c["n"]} runs undefined)'
        if c['conditioning']:
            ind += ' (ill-conditioned)'
        if c.get('fallback_plan_runs'):
            # METHOD.md "Whose plans"
            ind += f" (fallback plans in {c['fallback_plan_runs']} of {c['n']} runs)"
        verdict = _verdict_words(c['verdict'], c['n_defined'], 'contains 1',
                                 'below 1' if (c['ind_mean'] or 1) < 1 else 'above 1')
        lines.append('| ' + ' | '.join(([c['test']] if tests else []) + [c['planner']] + (
            [format_value(c['value'])] if values else []) + [
            f"{c['n_defined']}/{c['n']}" + (f" ({c['invalid']} invalid: crossed on red)"
                                             if c['invalid'] else ''), ind, verdict,
            _interval(c, 'U(J)', 3), _interval(c, 'U(J^B)', 3), _interval(c, 'U(J*)', 3),
            _interval(c, 'RMSE_s', 3), f"{c['on_green']}/{c['n']}",
            format_value(c['min_margin_s']),
            f"{format_value(c['stops_mean'], 2)} ({format_value(c['stops_max'])})",
            format_value(c['v_over_max'], 3),
            f"{format_value(c['governor_steps_mean'], 0)} / "
            f"{format_value(c['guard_steps_mean'], 0)}",
            str(c['dilemma_entries']),
            f"{format_value(c['fallbacks_mean'], 1)} ({format_value(c['deadline_fallbacks_mean'], 1)})"
            + ('' if c['latency_model'] == 'none' else f" [{c['latency_model']}]"),
            c['conditioning'] or 'ok'] + ([
                str(c['collisions']),
                f"{format_value(c['min_gap_m'], 2)} / {format_value(c['min_time_gap_s'], 2)}",
                f"{c['cut_ins']} ({format_value(c['longest_restore_s'], 2)})"
                + (f", {c['unrestored_cut_ins']} unrestored" if c['unrestored_cut_ins'] else '')
                + (f", {c['floor_violations']} steps below the floor" if c['floor_violations']
                   else ''),
                f"{format_value(c['gap_steps_mean'], 0)} / "
                f"{format_value(c['gap_brake_steps_mean'], 0)}"] if leads else [])) + ' |')
    return '\n'.join(lines) + '\n'


def _verdict_words(verdict: str, n: int, straddle: str, resolved: str) -> str:
    if verdict == 'resolved':
        return resolved
    if n < stats.MIN_RESOLVE_N:  # no interval of so few values is evidence either way
        return f'**n < {stats.MIN_RESOLVE_N}** (n = {n})'
    return f'**unresolved**: the interval {straddle}'


def difference_table(diffs: list[dict], parameter: str) -> str:
    """One row per planner difference; the swept parameter's column only where the rows
    have a value (a campaign's cells are its tests)."""
    if not diffs:
        return ''
    values = any(d['value'] is not None for d in diffs)
    head = ['test'] + ([parameter] if values else []) + [
        'difference', 'mean ± std [95 % CI]', 'pairing', 'verdict']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '|'.join(['---'] * len(head)) + '|']
    for d in diffs:
        s = stats.Summary(d['n'], d['diff_mean'], d['diff_std'], d['diff_ci_low'],
                          d['diff_ci_high'])
        verdict = _verdict_words(d['verdict'], d['n'], 'contains 0', 'resolved')
        cells = [d['test'] or '–'] + ([format_value(d['value'])] if values else []) + [
            f"{d['indicator']}({d['a']}) − {d['indicator']}({d['b']})", s.text(),
            d['pairing'], verdict]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def resolution_text(cells: list[dict], diffs: list[dict], parameter: str = 'value') -> str:
    """The sentences under the tables: which differences are resolved, which are not."""
    def where(d):
        parts = [p for p in (d['test'], None if d['value'] is None else
                             f'{parameter} = {format_value(d["value"])}') if p]
        return ' '.join(parts) or 'the sweep'
    res = [d for d in diffs if d['verdict'] == 'resolved']
    unres = [d for d in diffs if d['verdict'] != 'resolved']
    lines = []
    if res:
        lines.append('Planner differences resolved at 95 % (interval excludes 0): ' + '; '.join(
            f"{where(d)}: {d['a']} − {d['b']} = {d['diff_mean']:+.4f}" for d in res) + '.')
    if unres:
        lines.append('Planner differences **unresolved** (interval contains 0; these runs '
                     'cannot tell the planners apart): ' + '; '.join(
                         f"{where(d)}: {d['a']} − {d['b']}" for d in unres) + '.')
    flat = [c for c in cells if c['verdict'] == 'unresolved']
    if flat:
        lines.append(f'{len(flat)} of {len(cells)} cells are **unresolved** against 1 (their '
                     'interval contains 1: no loss or gain of the promised utility is shown).')
    same = [c for c in cells if c['n_defined'] > 1 and c['ind_std'] is not None
            and c['ind_std'] < 1e-12]
    if same:
        lines.append(f'{len(same)} cell(s) gave the same indicator for every seed: their card '
                     'has no random draw (no sensor noise, no V2X randomness), so the lockstep '
                     'repeats one run and the interval is no run-to-run spread. Add a '
                     'disturbance step (--disturbance light) or use the full graph, whose '
                     'timing jitter is its noise.')
    ill = [c for c in cells if c['conditioning']]
    if ill:
        lines.append(f'{len(ill)} cell(s) ill-conditioned (METHOD.md "Conditioning"): their '
                     'indicator is not to be read as a number.')
    return '\n\n'.join(lines) + '\n'


def method_text(convention: str = 'bench') -> str:
    return (f'Evaluation convention `{convention}` (METHOD.md). R and G: {DIRECTION}. Per cell: '
            'mean ± std (n − 1) [95 % CI of the mean: percentile bootstrap, '
            f'{stats.BOOTSTRAP_SAMPLES} resamples, seed {stats.BOOTSTRAP_SEED}]; "vs 1" is '
            '**unresolved** where the interval contains 1. Differences between planners are '
            'paired by seed. "on green": runs that crossed the stop line on green (ground '
            'truth); "min margin": time since the green began, negative = before the red '
            'ended. A run that crossed on red is invalid: counted in n, left out of every '
            'figure and difference. "stops", "v over v_max" (the true speed above the '
            "tracker's v_max) and the envelope's interventions (control steps the speed "
            'governor / the stop-line guard bound the command; dilemma-zone entries) cover '
            'every run.')


def row_table(rows: list[dict]) -> str:
    cols = ('test', 'planner', 'value', 'seed', 'kind', 'U(J)', 'U(J^B)', 'U(J*)', 'RMSE_s',
            'R', 'G', 'crossing_state', 'stops', 'v_over', *COUNT_KEYS, 'error')
    lines = ['| ' + ' | '.join(cols) + ' |', '|' + '|'.join(['---'] * len(cols)) + '|']
    for r in rows:
        lines.append('| ' + ' | '.join(format_value(r[c]) for c in cols) + ' |')
    return '\n'.join(lines) + '\n'


def markdown(meta: dict, cells: list[dict], rows: list[dict], diffs: list[dict],
             title: str = '# eco-sweep') -> str:
    lines = [title, '',
             f"Lockstep runs: {len(rows)} = {len(meta['planners'])} planner(s) × "
             f"{meta.get('cells_per_planner', len(meta['values']))} cell(s) × "
             f"{len(meta['seeds'])} seed(s) ({meta['seeds'][0]}…{meta['seeds'][-1]}); "
             f"parameter `{meta['parameter']}`.",
             f"Disturbance step: `{meta['disturbance']}`; overrides: "
             f"`{meta['overrides'] or {}}`; backend {meta['backend']} with "
             f"{meta['workers']} worker(s), {meta['skipped']} row(s) resumed; wall time "
             f"{meta['wall_time_s']:.1f} s.", '', method_text(), '', cell_table(cells)]
    if diffs:
        lines += ['## Planner differences', '', difference_table(diffs, meta['parameter'])]
    lines += [resolution_text(cells, diffs, meta['parameter'])]
    extensions = extension_table(rows, meta['parameter'])
    if extensions:
        lines += ['## Realised red extensions (SUMO)', '', extensions]
    lines += ['## Runs', '', row_table(rows)]
    return '\n'.join(lines)


EXTENSION_BINS = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)


def extension_table(rows: list[dict], parameter: str) -> str:
    """Per cell, the distribution of the red extensions SUMO's controller dealt the ego
    (its red above the shortest one): quantiles and counts per second. '' without any."""
    cells: dict[tuple, list[float]] = {}
    for r in rows:
        x = r.get('realised_extension_s')
        if x is not None and math.isfinite(x):
            cells.setdefault((r['test'], r['planner'], _key(r['value'])), []).append(float(x))
    if not cells:
        return ''
    bins = [f'[{a:g}, {b:g})' for a, b in zip(EXTENSION_BINS, EXTENSION_BINS[1:], strict=False)] + ['6 s']
    head = ['test', 'planner', parameter, 'n', 'min', 'p50', 'p95', 'max', *bins]
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for (test, planner, value), xs in cells.items():
        arr = np.asarray(xs)
        counts = [int(np.sum((arr >= a - 1e-9) & (arr < b - 1e-9)))
                  for a, b in zip(EXTENSION_BINS, EXTENSION_BINS[1:], strict=False)]
        counts.append(int(np.sum(arr >= EXTENSION_BINS[-1] - 1e-9)))
        q = np.percentile(arr, [0, 50, 95, 100])
        lines.append('| ' + ' | '.join([test or '–', planner, json.loads(value).__str__(),
                                        str(len(xs)), *(f'{v:.2f}' for v in q),
                                        *map(str, counts)]) + ' |')
    return '\n'.join(lines) + '\n'


def csv_text(records: list[dict], columns: list[str] | tuple[str, ...]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns), lineterminator='\n',
                            extrasaction='ignore')
    writer.writeheader()
    for r in records:
        writer.writerow({k: '' if r.get(k) is None else r.get(k) for k in columns})
    return buf.getvalue()


def plot_indicators(cells: list[dict], rows: list[dict], path: Path) -> Path:
    """Indicator with its 95 % CI per planner (one panel each): the mean and interval per
    cell, the seeds as points, the line at 1."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    planners = list(dict.fromkeys(c['planner'] for c in cells))
    fig, axes = plt.subplots(1, max(len(planners), 1), squeeze=False, sharey=True,
                             figsize=(max(5.0, 3.5 * len(planners) + 1), 4.0))
    rng = np.random.default_rng(0)  # fixed jitter: the figure is repeatable too
    for ax, planner in zip(axes[0], planners, strict=False):
        mine = [c for c in cells if c['planner'] == planner]
        for x, c in enumerate(mine):
            seeds = [r[c['indicator']] for r in rows if _cell_key(r) == (
                c['test'], planner, _key(c['value'])) and r[c['indicator']] is not None]
            ax.plot(x + rng.uniform(-0.12, 0.12, len(seeds)), seeds, '.', alpha=0.4,
                    color='#1f77b4')
            if c['ind_mean'] is None:
                continue
            lo, hi = c['ind_ci_low'], c['ind_ci_high']
            err = [[c['ind_mean'] - lo], [hi - c['ind_mean']]] if lo is not None else None
            colour = 'grey' if c['verdict'] == 'unresolved' else 'k'
            ax.errorbar([x], [c['ind_mean']], yerr=err, fmt='o', color=colour, capsize=4)
        ax.axhline(1.0, color='grey', lw=0.8, ls='--')
        ax.set_xticks(range(len(mine)))
        ax.set_xticklabels([' '.join(p for p in (c['test'], format_value(c['value'], 3)
                                                  if c['value'] is not None else '') if p)
                            or '(all)' for c in mine], fontsize=8, rotation=15)
        ax.set_title(planner)
        ax.grid(axis='y', alpha=0.3)
    names = sorted({c['indicator'] for c in cells})
    axes[0][0].set_ylabel(' / '.join(names) + ' (mean, 95 % CI; grey: unresolved vs 1)')
    fig.suptitle(f'indicator per planner ({DIRECTION})', fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def cell_columns(cells: list[dict]) -> list[str]:
    return list(dict.fromkeys(k for c in cells for k in c))


def write_outputs(out_dir: Path, meta: dict, rows: list[dict], cells: list[dict],
                  diffs: list[dict], title: str = '# eco-sweep') -> list[Path]:
    """sweep.json, summary.md, summary.csv (cells with CI columns), differences.csv,
    sweep_indicators.png; rows.parquet is written by the runner."""
    from eco_bringup.sim.runner import ROWS, write_parquet
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / ROWS, out_dir / 'sweep.json', out_dir / 'summary.md',
             out_dir / 'summary.csv', out_dir / 'differences.csv']
    paths[1].write_text(json.dumps({'meta': meta, 'cells': cells, 'differences': diffs,
                                    'runs': rows}, indent=2, default=str) + '\n')
    paths[2].write_text(markdown(meta, cells, rows, diffs, title))
    paths[3].write_text(csv_text(cells, cell_columns(cells)))
    paths[4].write_text(csv_text(diffs, cell_columns(diffs) or ['test']))
    paths.append(write_parquet(cells, tuple(cell_columns(cells)), out_dir / 'summary.parquet'))
    paths.append(plot_indicators(cells, rows, out_dir / 'sweep_indicators.png'))
    return paths


def finish(out_dir: Path, meta: dict, rows: list[dict], prog: str,
           title: str = '# eco-sweep') -> int:
    """Cells, differences and every file; the tables and the files on stdout; on stderr
    each failed run (`run_failure`) and, per cell, the runs without an indicator. Returns
    how many runs failed."""
    import sys
    cells = aggregate(rows, meta['parameter'])
    diffs = differences(rows)
    paths = write_outputs(out_dir, meta, rows, cells, diffs, title)
    print(cell_table(cells), end='')
    print(resolution_text(cells, diffs, meta['parameter']), end='')
    for path in paths:
        print(f'wrote {path}')
    undefined: dict[tuple, list[dict]] = {}
    failed = 0
    for r in rows:
        why = run_failure(r)
        if why:
            failed += 1
            print(f"{prog}: {_where(r)} seed {r['seed']}: {why}", file=sys.stderr)
        elif r['R'] is None and r['G'] is None:
            undefined.setdefault((*_cell_key(r), r.get('undefined_cause') or ''),
                                 []).append(r)
    for (*cell, reason), group in undefined.items():
        every = sum(1 for r in rows if _cell_key(r) == tuple(cell))
        seeds = ', '.join(str(r['seed']) for r in group)
        print(f'{prog}: note: {_where(group[0])}: indicator undefined in {len(group)} of '
              f'{every} runs (seeds {seeds}): {reason or "no reason recorded"}',
              file=sys.stderr)
    return failed


def _where(row: dict) -> str:
    return ' '.join(str(x) for x in (row['test'], row['planner'], row['value'])
                    if x not in ('', None))
