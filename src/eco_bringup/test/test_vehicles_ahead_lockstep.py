"""Vehicles ahead in the lockstep (issue 23): the scripted hard-braking, cut-in and queue
cards and SUMO queues, for every bench planner and a plugin written for API 1 that never
hears of the lead. No run may reach the lead, the time gap stays above the floor except
after a cut-in, which is restored in time, and the verdict is eco-eval's on the same data.
The 200-run version of this is a sweep: docs/BENCHMARKS.md, "Vehicles ahead"."""
from __future__ import annotations

import importlib

import pytest
from eco_bringup.card import load_card
from eco_bringup.sim.lockstep import LockstepConfig, crossed_on_green, run_lockstep, to_run_data
from eco_bringup.sim.sweep_cli import shipped_card
from eco_eval.evaluate import judge_gaps
from eco_planner_pkg.testing import install_lead_blind

PLANNERS = ('stop_and_go', 'analytical', 'optimization', 'leadblind')


@pytest.fixture
def lead_blind(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(install_lead_blind(tmp_path / 'site')))
    importlib.invalidate_caches()


def _run(card_name: str, planner: str, **sets):
    card = load_card(shipped_card(card_name)).to_dict()
    card['planner'] = {'plugin': planner}
    overrides = [f'{k}={v}' for k, v in sets.items()]
    return run_lockstep(LockstepConfig.from_card(card, overrides))


def _judged(result):
    g = result.gaps
    assert g.lead_reports > 0
    assert g.collisions == 0, g.as_dict()
    assert g.floor_violations == 0 and g.unrestored_cut_ins == 0, g.as_dict()
    assert result.end_reason == 'exit point reached' and crossed_on_green(result)
    return g


@pytest.mark.slow
@pytest.mark.parametrize('card_name', ('lead-hard-braking', 'lead-cut-in', 'lead-queue'))
def test_scripted_leads_are_never_reached_by_any_planner(lead_blind, card_name):
    acted = {}
    for planner in PLANNERS:
        result = _run(card_name, planner)
        g = _judged(result)
        acted[planner] = result.envelope['gap_steps'] + result.envelope['gap_brake_steps']
        if g.cut_ins:
            assert g.longest_restore_s <= g.as_dict()['restore_s']
    # the lead matters on these cards: the gap layer had work for the planner it hides from
    assert acted['leadblind'] > 0, acted


@pytest.mark.slow
def test_the_lockstep_verdict_is_eco_evals_on_the_same_data(lead_blind):
    result = _run('lead-cut-in', 'stop_and_go')
    assert result.gaps.cut_ins == 1
    assert judge_gaps(to_run_data(result)).as_dict() == result.gaps.as_dict()
    assert result.report.gaps.as_dict() == result.gaps.as_dict()


@pytest.mark.slow
@pytest.mark.parametrize('queue_vph', (300, 900))
def test_sumo_queues_are_never_reached(lead_blind, sumo, queue_vph):
    for planner in ('optimization', 'leadblind'):
        result = _run('sumo-queue', planner, **{'scenario.signal.sumo.queue_vph': queue_vph,
                                               'run.seed': 3})
        _judged(result)
