"""scenario.signal.source: sumo through the card, the judge and the lockstep: bad input
is one line before anything starts, the judge goes by what SUMO showed (never by its
forecast), and a lockstep run or sweep is SUMO's actuated intersection with the ego in it.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys

import pytest
from eco_bringup.card import load_card
from eco_bringup.lifecycle import Lifecycle, RecordedTruth
from eco_bringup.sim import runner
from eco_bringup.sim.lockstep import LockstepConfig, run_lockstep
from eco_bringup.sim.sweep_cli import main as sweep_main
from eco_bringup.sim.sweep_cli import shipped_card
from eco_bringup.testing import TEST_ENV
from eco_common.signal_truth import SignalRecord

SUMO_CARD = shipped_card('sumo-actuated')


def _eco_run_check(tmp_path, *overrides):
    env = {**os.environ, **TEST_ENV, 'ECO_RUNS_DIR': str(tmp_path)}
    env.pop('ECO_NETNS', None)
    args = [a for o in overrides for a in ('--set', o)]
    return subprocess.run([sys.executable, '-m', 'eco_bringup.run_cli', SUMO_CARD, '--check',
                           *args], capture_output=True, text=True, env=env, timeout=60)


@pytest.mark.parametrize('override, line', [
    ('scenario.signal.sumo.demand.N-X=300',
     'scenario.signal.sumo.demand.N-X: unknown movement'),
    ('scenario.signal.sumo.demand.N-S=-20',
     'scenario.signal.sumo.demand.N-S: must be >= 0, got -20'),
    ('scenario.signal.sumo.major_green.min_s=40',
     'scenario.signal.sumo.major_green: minDur 40 s > maxDur 33.6 s'),
])
def test_bad_sumo_input_is_one_line_before_any_process_starts(tmp_path, override, line, sumo):
    result = _eco_run_check(tmp_path, override)
    assert result.returncode == 2, result.stdout + result.stderr
    problems = [ln for ln in result.stderr.splitlines() if ln.startswith('  - ')]
    assert problems == [f'  - {problems[0][4:]}'] and line in problems[0], result.stderr
    assert 'Traceback' not in result.stderr
    assert not any(tmp_path.iterdir())  # no run directory, nothing started


def test_the_shipped_card_maps_onto_spat_sims_sumo_parameters(tmp_path, sumo):
    result = _eco_run_check(tmp_path)
    assert result.returncode == 0, result.stderr
    config = LockstepConfig.from_card(load_card(SUMO_CARD), ['scenario.signal.sumo.major_vph=1500'])
    spat = config.params['spat']
    assert spat['source'] == 'sumo' and spat['seed'] == 1
    assert sorted(spat['sumo_demand']) == ['E-W=60', 'N-S=750', 'S-N=750']


class _Forecast:
    """What a forecast said: green. The judge must not listen to it."""


def test_the_judge_waits_for_the_record_and_goes_by_what_the_signal_showed():
    record = SignalRecord()
    record.add('red', 90.0, 100.0)
    life = Lifecycle(160.0, 190.0, RecordedTruth(record))
    life.on_state(100.0, 159.0, 5.0)
    life.on_state(100.4, 161.0, 5.0)          # crosses at 100.2: the record ends at 100.0
    assert life.crossing_time == pytest.approx(100.2)
    assert life.judging and life.crossing_state == '' and life.violation is None
    record.add('green', 100.1, 100.3)         # the green began at 100.1, told at 100.3
    life.on_state(100.6, 162.0, 5.0)
    assert not life.judging and life.crossing_state == 'green'
    assert life.crossing_margin_s == pytest.approx(0.1, abs=1e-6)
    late = SignalRecord()
    late.add('red', 90.0, 100.0)
    life = Lifecycle(160.0, 161.0, RecordedTruth(late))
    life.on_state(100.0, 159.0, 5.0)
    life.on_state(100.4, 161.0, 5.0)          # past the exit, but not judged: not ended
    assert life.judging and not life.ended
    late.add('red', 90.0, 100.5)              # still red when it crossed: a violation
    life.on_state(100.6, 162.0, 5.0)
    assert life.violation is not None and life.violation.state == 'red' and life.ended


@pytest.mark.slow
def test_a_lockstep_run_meets_sumos_red_and_is_judged_by_sumos_signal(sumo):
    result = run_lockstep(LockstepConfig.from_card(load_card(SUMO_CARD), ['run.seed=3']))
    states = [s for s, _t in result.signal_truth]
    assert states[:2] == ['red', 'green'] and result.signal_truth[0][1] < 100.0
    green = result.signal_truth[1][1]
    assert result.crossing.state == 'green' and result.crossing.t >= green
    assert 0.0 <= result.realised_extension_s <= 6.0 + 1e-6
    assert result.realised_extension_s == pytest.approx(
        green - result.signal_truth[0][1] - result.red_min_s)
    report = result.report
    assert 'the signal as it ran' in report.benchmark_source
    g = result.indicator()
    assert g is not None and math.isfinite(g) and 0.9 < g < 1.1, report.indicators
    assert result.revisions == [0]
    # the benchmark driver met the same red as the ego, SUMO's, not the fixed plan's 34.8 s
    bench = report.benchmark_traj
    assert float(bench.t[int((bench.s >= 160.0).argmax())]) >= green


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_a_sumo_sweep_gives_the_same_rows_locally_and_on_ray(tmp_path, capsys, sumo,
                                                             ray_group):
    args = ('--scenario', 'sumo-actuated', '--planners', 'analytical', '--demand', '300',
            '1500', '--seeds', '1', '--no-progress')
    local, remote = tmp_path / 'local', tmp_path / 'ray'
    assert sweep_main([*args, '--out', str(local), '--workers', '2']) == 0, \
        capsys.readouterr().err
    assert sweep_main([*args, '--out', str(remote), '--backend', 'ray', '--workers', '2']) \
        == 0, capsys.readouterr().err
    rows = runner.read_parquet(local / runner.ROWS)
    assert rows == runner.read_parquet(remote / runner.ROWS)
    assert [r['value'] for r in rows] == [300.0, 1500.0]
    assert all(r['crossing_state'] == 'green' and r['G'] is not None for r in rows)
    assert all(r['realised_extension_s'] is not None for r in rows)
    summary = (local / 'summary.md').read_text()
    assert '## Realised red extensions (SUMO)' in summary
    assert 'major road demand (veh/h)' in summary


def test_a_cell_of_drawn_reds_is_conditioned_by_its_execution_loss_not_by_the_draw():
    from eco_bringup.sim.sweep import cell_conditioning
    # each seed met another red: U(J) spreads by ~2, the plans' promise moves with it
    rows = [{'U(J)': -44.0 - k, 'U(J*)': -43.95 - k, 'U(J^B)': -48.0 - k,
             'realised_extension_s': float(k), 'ill_conditioned': ''} for k in range(6)]
    assert cell_conditioning(rows) == ''
    fixed = [{**r, 'realised_extension_s': None} for r in rows]  # the same as repeats
    assert 'the repeat std of U(J) (' in cell_conditioning(fixed)
    noisy = [{**r, 'U(J)': r['U(J)'] + (3.0 if i % 2 else -3.0)} for i, r in enumerate(rows)]
    assert 'U(J) − U(J*) (a drawn disturbance)' in cell_conditioning(noisy)
