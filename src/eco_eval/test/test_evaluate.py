"""eco-eval end to end on synthetic bags (real messages, real files), and reader errors."""
from __future__ import annotations

import csv
import json

import pytest
from eco_bag.bag_reader import RunLoadError, load_run
from eco_bag.mcap_bag import BagOptions, BagWriter, TopicInfo
from eco_common.fuel import FuelModel
from eval_recorder.synthetic import SignalTiming, cruise, stop_and_go, write_synthetic_run

from eco_eval import evaluate_cli

CARD_R = {'name': 'synthetic', 'run': {'kind': 'robustness'}, 'evaluation': {'w1': 1.0, 'w2': 1.0}}


@pytest.fixture(scope='module')
def cruise_run(tmp_path_factory):
    return write_synthetic_run(tmp_path_factory.mktemp('runs') / 'cruise', duration=28.0,
                               reference=cruise(8.0), card=CARD_R)


def test_eco_eval_cruise_run_gives_r_one_and_exact_fuel(cruise_run, capsys):
    assert evaluate_cli.main([str(cruise_run), '--no-plots']) == 0
    report = json.loads((cruise_run / 'report.json').read_text())
    assert report['kind'] == 'R' and 'card' in report['kind_reason']
    assert report['indicators']['R']['value'] == pytest.approx(1.0, abs=1e-9)
    f = FuelModel()
    rate = f.alpha + f.beta * 8 + f.gamma * 64
    # s = -10 + 8 t: the window 0..190 m is 23.75 s of cruise
    assert report['executed']['t_pass'] == pytest.approx(23.75, abs=1e-9)
    assert report['executed']['energy'] == pytest.approx(rate * 23.75, rel=1e-9)
    assert report['tracking']['rmse_s'] == pytest.approx(0.0, abs=1e-9)
    assert report['benchmark']['stops'] == 1          # J^B stops at the red line
    assert report['config']['weights'] == {'w1': 1.0, 'w2': 1.0}
    assert report['config']['window_s'] == [0.0, 190.0]
    assert report['planner_status'] == {'messages': 280, 'fallbacks': 0, 'fallback_causes': {},
                                        'fallbacks_by': {}, 'fallback_broke_contract': 0,
                                        'plugins': ['synthetic'], 'solve_ms_median': 2.5,
                                        'solve_ms_max': 2.5}
    md = (cruise_run / 'report.md').read_text()
    assert '| U(J) | U(J^B) | U(J*) | RMSE (m) | R/G |' in md and 'R = 1.0000' in md
    row = next(csv.DictReader((cruise_run / 'report.csv').open()))
    assert float(row['R']) == pytest.approx(1.0, abs=1e-9)
    assert 'R = 1.0000' in capsys.readouterr().out


def test_options_are_used_and_reported(cruise_run):
    assert evaluate_cli.main([str(cruise_run), '--no-plots', '--w1', '0.5', '--w2', '2',
                              '--end-s', '150', '--kind', 'resilience',
                              '--fuel-coeffs', '0.1,0,0,0,0']) == 0
    report = json.loads((cruise_run / 'report.json').read_text())
    assert report['kind'] == 'G'
    assert report['config']['weights'] == {'w1': 0.5, 'w2': 2.0}
    assert report['config']['fuel_coefficients']['alpha'] == 0.1
    assert report['executed']['t_pass'] == pytest.approx(150 / 8, abs=1e-9)
    assert report['executed']['energy'] == pytest.approx(0.1 * 150 / 8, rel=1e-9)
    assert report['utility']['executed'] == pytest.approx(-0.5 * 150 / 8 - 2 * 0.1 * 150 / 8)


def test_offset_execution_red_extension_and_combined_table(tmp_path, cruise_run):
    ext = write_synthetic_run(tmp_path / 'extended', duration=62.0, reference=stop_and_go(),
                              executed=stop_and_go(wait=21.0), offset_s=0.0,
                              timing=SignalTiming(extension_s=2.0, extension_at=20.0))
    shifted = write_synthetic_run(tmp_path / 'shifted', duration=28.0, reference=cruise(8.0),
                                  offset_s=0.5)
    out = tmp_path / 'table'
    assert evaluate_cli.main([str(ext), str(shifted), str(cruise_run), '--out', str(out)]) == 0
    combined = json.loads((out / 'combined.json').read_text())
    assert [r['kind'] for r in combined] == ['G', 'R', 'R']
    assert 'revision changed' in combined[0]['kind_reason']
    assert combined[1]['tracking']['rmse_s'] == pytest.approx(0.5, abs=1e-9)
    assert combined[0]['executed']['stops'] == 1
    for name in ('plan_vs_actual.png', 'time_space.png', 'tracking_error.png', 'report.md'):
        assert (out / 'extended' / name).stat().st_size > 1000
    combined_md = (out / 'combined.md').read_text()
    # title, table (header, rule, 3 runs), the convention and direction sentence
    assert len(combined_md.splitlines()) == 2 + 2 + 3 + 2
    assert 'higher = better' in combined_md.splitlines()[-1]


def test_baseline_run_replaces_the_regenerated_benchmark(tmp_path, cruise_run):
    slow = write_synthetic_run(tmp_path / 'slow', duration=45.0, reference=cruise(5.0))
    assert evaluate_cli.main([str(cruise_run), '--baseline', str(slow), '--no-plots']) == 0
    report = json.loads((cruise_run / 'report.json').read_text())
    assert report['benchmark']['source'].startswith('baseline run')
    assert report['benchmark']['t_pass'] == pytest.approx(190 / 5, abs=1e-9)


def test_truncated_and_foreign_files_give_clear_errors(tmp_path, cruise_run, capsys):
    data = (cruise_run / 'run.mcap').read_bytes()
    torn = tmp_path / 'torn.mcap'
    torn.write_bytes(data[:len(data) // 2])
    with pytest.raises(RunLoadError, match='truncated MCAP.*--allow-truncated'):
        load_run(torn)
    partial = load_run(torn, allow_truncated=True)
    assert partial.truncated and 0 < len(partial.executed) < 28 * 50
    foreign = tmp_path / 'foreign.mcap'
    foreign.write_text('{"not": "an mcap"}')
    with pytest.raises(RunLoadError, match='not an MCAP file'):
        load_run(foreign)
    other = tmp_path / 'other'
    bag = BagWriter(other, BagOptions())
    bag.add_topic(TopicInfo('/x', 'std_msgs/msg/String'))
    bag.close()
    with pytest.raises(RunLoadError, match='no such file'):
        load_run(tmp_path / 'missing')
    assert evaluate_cli.main([str(other), '--no-plots']) == 1
    assert 'no executed trajectory' in capsys.readouterr().err
    assert evaluate_cli.main([str(foreign)]) == 1


def test_a_run_that_stops_short_of_the_end_point_gets_no_indicator(tmp_path):
    # 12 s of cruise at 8 m/s from -10 m ends at 86 m, well before the 190 m end point
    run = write_synthetic_run(tmp_path / 'short', duration=12.0, reference=cruise(8.0),
                              card=CARD_R)
    assert evaluate_cli.main([str(run), '--no-plots']) == 0
    report = json.loads((run / 'report.json').read_text())
    assert report['executed']['complete'] is False
    assert report['indicators']['R']['value'] is None
    assert 'executed trajectory does not reach the end point 190.0 m' in \
        report['indicators']['R']['reason']


@pytest.mark.parametrize('every, flagged', [(4, True), (10, False), (20, False)])
def test_an_indicator_made_mostly_of_fallback_plans_says_so(tmp_path, capsys, every, flagged):
    """METHOD.md "Whose plans": above 10 % of cycles with a fallback plan the indicator is
    shown with that share (report.md, report.json, report.csv, the console); at or below
    10 % it is the planner's."""
    run = write_synthetic_run(tmp_path / 'run', duration=28.0, reference=cruise(8.0),
                              card=CARD_R, fallback_every=every)
    assert evaluate_cli.main([str(run), '--no-plots']) == 0
    report = json.loads((run / 'report.json').read_text())
    assert report['planner_status']['fallbacks'] == -(-280 // every)
    why = report['indicators']['R']['fallback_plans']
    row = next(csv.DictReader((run / 'report.csv').open()))
    md = (run / 'report.md').read_text()
    out = capsys.readouterr().out
    if not flagged:
        assert why == '' and row['fallback_plans'] == '' and 'fallback plans' not in md
        assert 'R = 1.0000' in out and 'fallback plans' not in out
        return
    assert report['planner_status']['fallbacks_by'] == {'bench': 70}
    assert why == ('70 of 280 planner cycles (25 %) were fallback plans (contract 70; made by: '
                   'bench 70), not '
                   "synthetic's: above 10 % the indicator measures them as much as synthetic")
    assert row['fallback_plans'] == f'R: {why}'
    assert f'R = 1.0000 (fallback plans: {why})' in md
    assert f'R = 1.0000 (fallback plans: {why})' in out
    assert f'R is not the planner\'s alone (METHOD.md, "Whose plans"): {why}.' in md
