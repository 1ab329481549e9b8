"""Sweeps and lockstep campaigns: statistics, backends, Parquet rows, resume (real runs)."""
from __future__ import annotations

import json
import math
import operator
import os
import signal
import subprocess
import sys
import threading

import pytest
from eco_bringup.lifecycle import END_TIME_LIMIT, END_TIMEOUT
from eco_bringup.sim import runner, stats
from eco_bringup.sim import sweep as S
from eco_bringup.sim.sweep_cli import main as sweep_main
from eco_eval.metrics import UNDEFINED_NO_PROMISE, UNDEFINED_SHORT


def test_bootstrap_interval_is_repeatable_and_brackets_the_mean():
    xs = [1.0, 1.02, 0.98, 1.05, 0.97, 1.01]
    a, b = stats.summarize(xs), stats.summarize(xs)
    assert a == b  # fixed seed: the same table every time
    assert a.ci_low < a.mean < a.ci_high and a.n == 6
    assert a.straddles(1.0) and stats.verdict(a, 1.0) == 'unresolved'
    assert stats.verdict(stats.summarize([x + 0.5 for x in xs]), 1.0) == 'resolved'
    # fewer than MIN_RESOLVE_N values are neither resolved nor said to contain 1
    assert stats.verdict(stats.summarize([2.0, 2.1]), 1.0) == 'n < 5'
    assert stats.summarize([1.0]).ci_low is None
    assert stats.summarize([1.0]).ci_low is None and stats.summarize([]).mean is None


def test_planner_difference_is_paired_by_seed():
    a = {s: 1.0 + 0.01 * s for s in range(1, 7)}
    b = {s: 0.9 + 0.01 * s for s in range(1, 7)}  # same seed effect, 0.1 apart
    diff, pairing = stats.difference(a, b)
    assert pairing == 'paired' and diff.mean == pytest.approx(0.1)
    assert diff.ci_low == pytest.approx(0.1) and stats.verdict(diff, 0.0) == 'resolved'
    _, pairing = stats.difference(a, {s: v for s, v in b.items() if s < 6})
    assert pairing == 'unpaired'


def _row(seed, planner='a', R=1.0, state='green', **extra):
    row = {k: None for k in S.ROW_COLUMNS}
    row.update(test='', planner=planner, value=None, seed=seed, kind='R', R=R,
               crossing_state=state, crossing_margin_s=1.0, ill_conditioned='',
               stops=1, v_over=0.0, governor_steps=10, guard_steps=0, dilemma_entries=0)
    row.update(extra)
    return row


def test_a_run_that_crossed_on_red_is_invalid_in_every_table():
    rows = [_row(s, R=1.0 + 0.01 * s) for s in range(1, 6)]
    rows.append(_row(6, R=9.0, state='red', stops=7, v_over=0.4, guard_steps=30,
                     dilemma_entries=1))
    rows += [_row(s, planner='b', R=0.5) for s in range(1, 7)]
    cell = next(c for c in S.aggregate(rows, 'value') if c['planner'] == 'a')
    # the red run's R = 9 counts nowhere: not in the mean, not in the paired difference
    assert cell['n'] == 6 and cell['invalid'] == 1 and cell['n_defined'] == 5
    assert cell['ind_mean'] == pytest.approx(1.03)
    assert S.invalid_reason(rows[5]) == 'crossed on red' and S.invalid_reason(rows[0]) == ''
    diff = S.differences(rows)[0]
    assert diff['n'] == 5
    # what the runs did is stated for every run, the invalid one included
    assert cell['stops_max'] == 7 and cell['stops_mean'] == pytest.approx(2.0)
    assert cell['v_over_max'] == pytest.approx(0.4) and cell['dilemma_entries'] == 1
    table = S.cell_table(S.aggregate(rows, 'value'))
    assert '5/6 (1 invalid: crossed on red)' in table
    assert '2.00 (7)' in table


def test_a_sweep_fails_on_what_fails_a_run_not_on_an_undefined_indicator(tmp_path, capsys):
    """The lockstep judges a run as eco-run does: an error, a crossing on red and a
    collision fail it; an undefined indicator (the plans promised no gain) is a result.
    So does a time limit before the exit point (TIMEOUT), unless the card runs to its time
    limit on purpose. Before 2026-12-25 the sweep failed on an undefined indicator and
    passed a red run."""
    no_gain, short = UNDEFINED_NO_PROMISE, UNDEFINED_SHORT
    rows = [_row(1), _row(2, R=None, undefined_cause=no_gain),
            _row(3, R=None, undefined_cause=no_gain), _row(4, state='red'),
            _row(5, collisions=1), _row(6, R=None, error='RuntimeError: boom'),
            _row(7, R=None, end_reason=END_TIMEOUT, undefined_cause=short),
            _row(8, R=None, end_reason=END_TIME_LIMIT, undefined_cause=short)]
    meta = {'parameter': '(none)', 'planners': ['a'], 'values': [None], 'seeds': [1],
            'disturbance': None, 'overrides': None, 'backend': 'serial', 'workers': 1,
            'skipped': 0, 'wall_time_s': 0.0}
    assert S.finish(tmp_path, meta, rows, 'eco-sweep') == 4
    err = capsys.readouterr().err.splitlines()
    assert err == ['eco-sweep: a seed 4: crossed on red',
                   'eco-sweep: a seed 5: 1 collision(s) with the vehicle ahead',
                   'eco-sweep: a seed 6: RuntimeError: boom',
                   'eco-sweep: a seed 7: time limit expired before the exit point',
                   f'eco-sweep: note: a: indicator undefined in 2 of 8 runs (seeds 2, 3): '
                   f'{no_gain}',
                   f'eco-sweep: note: a: indicator undefined in 1 of 8 runs (seeds 8): {short}']
    assert S.finish(tmp_path, meta, rows[:3], 'eco-sweep') == 0


def test_a_run_out_of_time_before_the_exit_point_fails_the_sweep(tmp_path, capsys):
    """Real lockstep runs cut at 15 s, short of the exit point: with end_on_exit (the
    default) eco-run would end it TIMEOUT, and the sweep fails it on one line; a card that
    runs to its time limit on purpose passes, its indicator undefined with the cause."""
    short = ['--planners', 'analytical', '--seeds', '1', '--no-progress',
             '--set', 'run.limits.time_s=15']
    assert sweep_main([*short, '--out', str(tmp_path / 'a')]) == 1
    err = capsys.readouterr().err
    assert 'eco-sweep: analytical seed 1: time limit expired before the exit point' in err
    assert 'Traceback' not in err
    assert sweep_main([*short, '--set', 'run.limits.end_on_exit=false',
                       '--out', str(tmp_path / 'b')]) == 0
    err = capsys.readouterr().err
    assert f'indicator undefined in 1 of 1 runs (seeds 1): {UNDEFINED_SHORT}' in err


def _sweep(out, *extra):
    return sweep_main(['--planners', 'analytical', 'optimization', '--seeds', '2',
                       '--no-progress', '--out', str(out), *extra])


def test_sweep_writes_parquet_rows_with_ci_summary_and_resumes(tmp_path, capsys):
    out = tmp_path / 'sweep'
    assert _sweep(out, '--workers', '1') == 0, capsys.readouterr().err
    rows = runner.read_parquet(out / runner.ROWS)
    assert [(r['planner'], r['seed']) for r in rows] == [
        ('analytical', 1), ('analytical', 2), ('optimization', 1), ('optimization', 2)]
    cells = runner.read_parquet(out / 'summary.parquet')
    for cell in cells:
        assert cell['ind_ci_low'] <= cell['ind_mean'] <= cell['ind_ci_high']
        assert cell['U(J)_std'] is not None and cell['RMSE_s_mean'] > 0
        assert cell['verdict'] == 'n < 5'  # n = 2 < MIN_RESOLVE_N
    text = (out / 'summary.md').read_text()
    assert '1 = the promised gain was kept; higher = better' in text
    assert 'Evaluation convention `bench`' in text and '**n < 5** (n = 2)' in text
    assert 'ind_ci_low' in (out / 'summary.csv').read_text().splitlines()[0]
    # an interrupted sweep: one row finished, the Parquet file not written yet
    (out / runner.PARTIAL).write_text(json.dumps(rows[1], default=str) + '\n{"job": "x')
    (out / runner.ROWS).unlink()
    assert _sweep(out, '--workers', '2') == 0
    meta = json.loads((out / 'sweep.json').read_text())['meta']
    assert meta['skipped'] == 1
    assert runner.read_parquet(out / runner.ROWS) == rows  # the same rows, any worker count
    assert not (out / runner.PARTIAL).exists()


@pytest.mark.timeout(60)
def test_pool_workers_are_not_forks_of_a_threaded_parent_and_obey_sigterm():
    """CI hung here (2026-12-15): in a pytest process with threads, a forked pool worker
    hung on an inherited lock; it had also inherited SIG_IGN for SIGTERM (left by an
    in-process eco-run), so the pool's SIGTERM did not end it and the join never returned."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the autouse fixture restores it
    stop = threading.Event()
    threading.Thread(target=stop.wait, daemon=True).start()  # a thread, as DDS leaves
    try:
        parents = set(runner.execute(operator.call, [os.getppid] * 4, workers=2))
        handlers = set(runner.execute(signal.getsignal, [signal.SIGTERM] * 4, workers=2))
        roots = sorted(runner.execute(math.sqrt, [1.0, 4.0, 9.0, 16.0], workers=2))
    finally:
        stop.set()
    assert os.getpid() not in parents  # started by the fork server, not forked from here
    assert handlers == {signal.SIG_DFL}
    assert roots == [1.0, 2.0, 3.0, 4.0]
    # a consumer that stops early (an error in the caller) ends the pool too
    early = runner.execute(math.sqrt, [1.0, 4.0, 9.0], workers=2)
    assert next(early) in (1.0, 2.0, 3.0)
    early.close()


def test_rerunning_one_seed_gives_an_identical_row():
    job = S.build_jobs({}, ['optimization'], None, [3])[0]
    first, again = S.run_job(job)[1], S.run_job(job)[1]
    assert first == again and first['G'] is not None and first['error'] == ''


def test_a_row_does_not_depend_on_the_runs_before_it_in_the_process():
    """A process keeps the QP solver, the parsed DBCs and the plugin scan across runs; the
    row of a run after other runs is the row of the same run in a fresh process."""
    job = S.build_jobs({}, ['optimization'], None, [2])[0]
    other = S.build_jobs({'scenario': {'red_extension': {'seconds': 4.0}},
                          'vehicle': {'disturbance': {'actuator_lag_s': 0.3}}},
                         ['optimization'], None, [5])[0]
    S.run_job(other)
    after_other = S.run_job(job)[1]
    code = ('import json, sys\nfrom eco_bringup.sim import sweep as S\n'
            'job = S.build_jobs({}, ["optimization"], None, [2])[0]\n'
            'print(json.dumps(S.run_job(job)[1], default=str))')
    fresh = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                           timeout=120, check=True)
    expected = json.loads(fresh.stdout.strip().splitlines()[-1])
    assert json.loads(json.dumps(after_other, default=str)) == expected


@pytest.mark.timeout(400)  # Ray's start-up alone took 17 s on the loaded host, and it varies
def test_ray_backend_gives_the_local_rows(tmp_path, capsys, ray_group):
    # Two jobs (one per planner, both workers busy) run once per backend: the 8-job grid
    # took 114 s locally plus Ray's 17 s start and its 8 jobs, 298 s in all on the loaded
    # 2-core host, against the suite's 300 s timeout. What this test holds, that Ray's rows
    # equal the local ones, does not need more jobs.
    # the workers of a cluster the sweep starts run at its priority, not Ray's nice 15
    # (at which two busy processes beside the suite stretched this test to 298 s)
    niceness = list(runner.execute(lambda _job: os.nice(0), [0, 0], backend='ray',
                                   workers=2))  # a lambda travels by value to the workers
    assert niceness == [os.nice(0)] * 2
    local, remote = tmp_path / 'local', tmp_path / 'ray'
    lean = ('--planners', 'analytical', 'optimization', '--seeds', '1', '--no-progress',
            '--red-extension', '4')
    assert sweep_main([*lean, '--out', str(local), '--workers', '1']) == 0, \
        capsys.readouterr().err
    assert sweep_main([*lean, '--out', str(remote), '--backend', 'ray', '--workers', '2']) \
        == 0, capsys.readouterr().err
    assert runner.read_parquet(remote / runner.ROWS) == runner.read_parquet(local / runner.ROWS)
    assert runner.read_parquet(remote / 'summary.parquet') == \
        runner.read_parquet(local / 'summary.parquet')


def test_backend_errors_are_one_line(tmp_path, capsys):
    assert _sweep(tmp_path / 'x', '--address', 'auto') == 2
    assert capsys.readouterr().err.strip() == 'eco-sweep: --address is for --backend ray'
