"""Campaign definitions, the run matrix, resume semantics and the combined table.

The resume test drives `execute` with a small stand-in for eco-run (a real process that
writes what eco-run writes and exits with its codes); the full-graph campaigns are opt-in
(test_full_graph.py, ECO_RUN_CAMPAIGNS=1).
"""
from __future__ import annotations

import csv
import json
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from eco_bringup.campaign import (
    CampaignState,
    execute,
    find_definition,
    fingerprint,
    load_definition,
    plan_runs,
)
from eco_bringup.campaign_report import metrics, write_campaign_report
from eco_bringup.card import parse_card
from eco_bringup.schema import CardError


def test_paper_resilience_is_4_scenarios_by_2_planners():
    defn = load_definition(find_definition('paper-resilience'))
    runs = plan_runs(defn)
    assert [r.id for r in runs] == [f's{i}-{p}' for i in range(1, 5)
                                    for p in ('optimization', 'analytical')]
    extensions = [parse_card(r.card).scenario.red_extension.seconds for r in runs[::2]]
    assert extensions == [0.0, 2.0, 4.0, 6.0]
    for run in runs:
        card = parse_card(run.card)
        assert card.run.kind == 'resilience'
        assert card.scenario.red_extension.trigger == 'arrival'
        assert card.planner.plugin == run.planner


def test_paper_robustness_is_a_growing_ladder_by_2_planners():
    runs = plan_runs(load_definition(find_definition('paper-robustness')))
    assert len(runs) == 6
    cards = [parse_card(r.card) for r in runs[::2]]
    delays = [c.vehicle.disturbance.actuator_delay_s for c in cards]
    lags = [c.vehicle.disturbance.actuator_lag_s for c in cards]
    gains = [abs(c.vehicle.disturbance.gain_error) for c in cards]
    noise = [c.vehicle.disturbance.speed_noise for c in cards]
    for ladder in (delays, lags, gains, noise):
        assert ladder == sorted(ladder) and ladder[0] < ladder[-1]
    assert all(c.run.kind == 'robustness' and c.scenario.red_extension.seconds == 0
               for c in cards)


def test_bad_definitions_are_named(tmp_path):
    base = Path(__file__).resolve().parents[1] / 'config' / 'cards' / 'default.yaml'
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'name': 'bad', 'base_card': str(base), 'planners': ['mpc'],
                                   'tests': [{'id': 'a', 'overrides': {'scenario.x': 1}},
                                             {'id': 'a'}], 'colour': 'red'}))
    with pytest.raises(CardError) as info:
        plan_runs(load_definition(bad))
    text = str(info.value)
    assert "planners[0]: unknown planner 'mpc'; available planners:" in text
    assert 'tests[1].id: duplicate id' in text
    assert 'colour: unknown key' in text
    good = tmp_path / 'good.yaml'
    good.write_text(yaml.safe_dump({'name': 'g', 'base_card': str(base),
                                    'tests': [{'id': 'a', 'overrides': {'scenario.x': 1}}]}))
    with pytest.raises(CardError, match=r'tests.a \(optimization\): scenario.x: unknown key'):
        plan_runs(load_definition(good))
    with pytest.raises(CardError, match='no campaign'):
        find_definition('paper-nothing')


# Stand-in for eco-run: exit code from the card's description ('exit=N'), writes what
# eco-run writes. A marker file makes the first attempt of a run fail when asked.
FAKE_RUN = textwrap.dedent('''
    import json, sys, yaml, pathlib
    card = yaml.safe_load(open(sys.argv[1]))
    run_dir = pathlib.Path(sys.argv[3]); run_dir.mkdir(parents=True)
    code = int(open(sys.argv[4]).read()) if pathlib.Path(sys.argv[4]).exists() else 0
    ext = card.get('scenario', {}).get('red_extension', {}).get('seconds', 0.0)
    (run_dir / 'eco-run.json').write_text(json.dumps({'cause': f'fake {code}'}))
    # the analytical planner's runs read as mostly fallback plans (METHOD.md "Whose plans")
    mostly_fallbacks = card.get('planner', {}).get('plugin') == 'analytical'
    if code == 0:
        (run_dir / 'report.json').write_text(json.dumps({
            'indicators': {'G': {'value': (10.0 - ext) / 11.0, 'reason': '',
                                 'fallback_plans': '50 of 100 planner cycles (50 %) were '
                                 'fallback plans' if mostly_fallbacks else ''}},
            'utility': {'executed': -40.0 - ext, 'benchmark': -50.0, 'stitched_plan': -39.0},
            'tracking': {'rmse_s': 0.1}}))
    with open(sys.argv[5], 'a') as fh:
        fh.write(run_dir.name + '\\n')
    sys.exit(code)
''')


def test_interrupted_campaign_resumes_and_skips_completed_runs(tmp_path):
    defn = load_definition(find_definition('paper-resilience'))
    runs = plan_runs(defn)
    script = tmp_path / 'fake_run.py'
    script.write_text(FAKE_RUN)
    code_file = tmp_path / 'next_code'
    journal = tmp_path / 'journal'

    def runner(card_file, run_dir, allow_network):
        return [sys.executable, str(script), str(card_file), '--run-dir', str(run_dir),
                str(code_file), str(journal)]

    camp = tmp_path / 'camp'
    camp.mkdir()
    state = CampaignState.open(camp / 'state.json', defn.name, fingerprint(runs))
    # First pass: run 3 is interrupted (eco-run exits 130): the campaign stops there.
    from eco_bringup.campaign import CampaignInterrupted
    calls = {'n': 0}

    def counting_runner(*args):
        calls['n'] += 1
        code_file.write_text('130' if calls['n'] == 3 else '0')
        return runner(*args)

    with pytest.raises(CampaignInterrupted):
        execute(runs, camp, state, False, True, log=lambda m: None,
                runner=counting_runner)
    saved = json.loads((camp / 'state.json').read_text())
    assert [saved['runs'][r.id]['status'] for r in runs[:3]] == ['done', 'done', 'running']
    # Resume (new state object, as a new process would): done runs are skipped, the
    # interrupted one runs again in a fresh directory, its first directory kept aside.
    code_file.write_text('0')
    state = CampaignState.open(camp / 'state.json', defn.name, fingerprint(runs))
    execute(runs, camp, state, False, True, log=lambda m: None, runner=runner)
    ran = journal.read_text().split()
    assert ran.count(runs[0].id) == 1 and ran.count(runs[2].id) == 2
    assert len(ran) == 9
    assert (camp / 'runs' / f'{runs[2].id}.running-1').is_dir()
    failures = write_campaign_report(defn, runs, state, camp)
    assert failures == []
    table = (camp / 'summary.md').read_text()
    assert '| test | planner | seed | U(J) | U(J^B) | U(J*) | RMSE | G | status |' in table
    assert table.count('| done |') == 8
    # the cells of the runs made mostly of fallback plans say so; the others do not
    cells = [line for line in table.splitlines()
             if line.startswith('| Scenario') and ' | G = ' in line]
    flagged = [line for line in cells if '(fallback plans in ' in line]
    assert len(cells) == 8 and len(flagged) == 4
    assert all('| analytical |' in line for line in flagged)
    rows = list(csv.DictReader((camp / 'summary.csv').open()))
    assert {r['planner'] for r in rows if r['fallback_plans']} == {'analytical'}
    assert (camp / 'compare_indicator.png').stat().st_size > 1000
    # A changed definition is refused, not mixed in.
    with pytest.raises(CardError, match='different definition'):
        CampaignState.open(camp / 'state.json', defn.name, 'other')


def test_failed_runs_are_reported_and_retried(tmp_path, capsys):
    defn = load_definition(find_definition('paper-robustness'))
    runs = plan_runs(defn)[:2]
    script = tmp_path / 'fake_run.py'
    script.write_text(FAKE_RUN)
    code_file = tmp_path / 'code'
    journal = tmp_path / 'journal'
    code_file.write_text('6')

    def runner(card_file, run_dir, allow_network):
        return [sys.executable, str(script), str(card_file), '--run-dir', str(run_dir),
                str(code_file), str(journal)]

    camp = tmp_path / 'c'
    camp.mkdir()
    state = CampaignState.open(camp / 'state.json', defn.name, fingerprint(runs))
    execute(runs, camp, state, False, True, log=lambda m: None, runner=runner)
    failures = write_campaign_report(defn, runs, state, camp)
    assert len(failures) == 2 and 'exit 6' in failures[0]
    code_file.write_text('0')
    execute(runs, camp, state, False, False, log=lambda m: None, runner=runner)
    assert journal.read_text().split().count(runs[0].id) == 1  # --no-retry keeps them
    execute(runs, camp, state, False, True, log=lambda m: None, runner=runner)
    assert write_campaign_report(defn, runs, state, camp) == ['t1-optimization (report has no R)',
                                                             't1-analytical (report has no R)']
    # an indicator eco-eval left undefined, with its reason, is a result, as eco-run and the
    # lockstep sweep take it: named, not a failure (a report without the indicator is one)
    run_dir = Path(state.data['runs'][runs[0].id]['run_dir'])
    (run_dir / 'report.json').write_text(json.dumps({'indicators': {'R': {
        'value': None, 'reason': 'the plans promise no gain over the benchmark'}}}))
    capsys.readouterr()
    assert write_campaign_report(defn, runs, state, camp) == ['t1-analytical (report has no R)']
    assert json.loads((camp / 'summary.json').read_text())['undefined'] == [
        't1-optimization (R undefined: the plans promise no gain over the benchmark)']
    assert 'eco-campaign: note: t1-optimization (R undefined: ' in capsys.readouterr().err


def test_metrics_read_the_eval_report_layout():
    report = {'indicators': {'R': {'value': 1.1, 'reason': ''},
                             'G': {'value': None, 'reason': 'undefined'}},
              'utility': {'executed': -41.7, 'benchmark': -49.2, 'stitched_plan': -44.1},
              'tracking': {'rmse_s': 0.035}, 'executed': {'stops': 2}}
    assert metrics(report) == {'U(J)': -41.7, 'U(J^B)': -49.2, 'U(J*)': -44.1,
                               'RMSE': 0.035, 'stops': 2.0, 'R': 1.1, 'G': None}
    assert metrics({})['U(J)'] is None
