"""A third-party planner's five faults in the lockstep, with the node's deadline charged
(run.planning_latency: measured): the same contract, fallback and causes as the full graph
(test_plan_faults_full_graph.py), and the run's indicator says what it measured."""
from __future__ import annotations

import importlib

import pytest
from eco_bringup.sim.lockstep import LockstepConfig, crossed_on_green, run_lockstep
from eco_planner_pkg.status import fallback_cause
from eco_planner_pkg.testing import install_fault_cycle


@pytest.fixture
def fault_cycle(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(install_fault_cycle(tmp_path / 'site')))
    importlib.invalidate_caches()


@pytest.mark.slow
def test_five_plugin_faults_in_the_lockstep_never_move_the_car_through_red(fault_cycle):
    card = {'planner': {'plugin': 'faultcycle'}, 'run': {'planning_latency': 'measured'}}
    result = run_lockstep(LockstepConfig.from_card(card))
    assert result.end_reason == 'exit point reached' and crossed_on_green(result)
    causes: dict[str, int] = {}
    for _t, st in result.planner_status:
        cause = fallback_cause(st['status'])
        causes[cause] = causes.get(cause, 0) + 1
    assert causes.get('planner_exception', 0) == 10, causes   # raise: ten calls
    assert causes.get('deadline', 0) >= 10, causes            # slow: given up, then busy
    assert causes.get('contract', 0) >= 30, causes            # nan, red, short
    summary = result.report.planner_status
    assert summary['fallback_causes'] == {k: v for k, v in sorted(causes.items()) if k}
    # the indicator is shown only as what it is: a number, or undefined with the reason
    ind = result.report.indicators[0]
    assert (ind.value is None) == bool(ind.reason)
