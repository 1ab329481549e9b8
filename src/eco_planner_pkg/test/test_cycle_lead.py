"""The vehicle ahead through the planner cycle: who is told of it, the plan contract's lead
rule, and the bench's fallback (the stop-and-go driver) following it."""
from __future__ import annotations

import numpy as np
import pytest
from eco_common.lead import FOLLOW_MIN_GAP_M, LOST, predict
from eco_common.trajectory import Trajectory
from eco_planner_pkg.contract import INTO_LEAD, PlanContract, lead_overlap
from eco_planner_pkg.cycle import make_planner_cycle
from eco_planner_pkg.plugin_api import PlannerLimits, SignalView, api_label, takes_lead
from eco_planner_pkg.plugins.stop_and_go import StopAndGoPlanner
from eco_planner_pkg.scenarios import reference_spat
from eco_planner_pkg.testing import write_plugin_distribution

NOW = 100.0

PLUGINS = '''
import numpy as np
from eco_common.trajectory import Trajectory
from eco_planner_pkg.plugin_api import PlannerPlugin

SEEN = []


class _Cruise(PlannerPlugin):
    def configure(self, params):
        self._apply_params(params)

    def reset(self):
        pass

    def _cruise(self, ego, now):
        t = now + self.limits.dt * np.arange(300)
        v = np.full(len(t), 8.0)
        return Trajectory.from_arrays(t, ego.s + 8.0 * (t - now), v, np.zeros(len(t)), now,
                                      self.name, case="cruise", t_arrival=None,
                                      v_arrival=None, fallback=False, status="ok")


class OldStyle(_Cruise):
    api_version = 1
    name = "oldstyle"

    def plan(self, ego, signal, now):       # API 1: no lead, and it would break on one
        SEEN.append(("oldstyle", None))
        return self._cruise(ego, now)


class Inherited(_Cruise):
    name = "inherited"                      # no api_version: it inherits the newest

    def plan(self, ego, signal, now):       # ... but was written without the lead
        SEEN.append(("inherited", None))
        return self._cruise(ego, now)


class Aware(_Cruise):
    api_version = 3
    name = "aware"

    def plan(self, ego, signal, now, lead=None):   # told of the lead, and ignores it
        SEEN.append(("aware", lead))
        return self._cruise(ego, now)
'''


@pytest.fixture
def plugins(tmp_path, monkeypatch):
    write_plugin_distribution(tmp_path, 'eco_lead_probe_plugins', PLUGINS,
                              {n: f'eco_lead_probe_plugins:{c}' for n, c in
                               (('oldstyle', 'OldStyle'), ('inherited', 'Inherited'),
                                ('aware', 'Aware'))})
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib
    importlib.invalidate_caches()
    module = importlib.import_module('eco_lead_probe_plugins')   # written just above
    module.SEEN.clear()
    return module


def _cycle(name):
    cycle = make_planner_cycle({'planner': name})
    cycle.on_spat(reference_spat(t0=NOW - 40.0, stamp=NOW), NOW)   # green for 50 s
    cycle.on_odom(20.0, 8.0, NOW, NOW)
    return cycle


def test_only_a_plugin_whose_plan_takes_the_lead_is_given_it(plugins):
    lead = predict(40.0, 4.0, 0.0, 4.6, NOW)
    for name in ('oldstyle', 'inherited', 'aware'):
        cycle = _cycle(name)
        assert cycle.on_lead(lead, NOW) == ''
        result = cycle.step(NOW)
        assert result.plan is not None, result.report
    seen = dict(plugins.SEEN)
    assert set(seen) == {'oldstyle', 'inherited', 'aware'}   # none raised a TypeError
    assert seen['aware'] is lead
    from eco_planner_pkg.registry import planner_class
    assert not takes_lead(planner_class('oldstyle')) and not takes_lead(planner_class('inherited'))
    assert api_label(planner_class('inherited')) == 'API 3, without the lead'


def test_a_plan_into_the_lead_breaks_the_contract_of_a_plugin_told_of_it(plugins):
    lead = predict(30.0, 4.0, 0.0, 4.6, NOW)   # 10 m ahead at 4 m/s: reached in 2.5 s
    aware = _cycle('aware')
    aware.on_lead(lead, NOW)
    result = aware.step(NOW)
    assert result.report.fallback and f'contract:{INTO_LEAD}' in result.report.status
    # the bench's fallback, the stop-and-go driver, follows the lead instead
    assert lead_overlap(result.plan, lead) is None
    blind = _cycle('oldstyle')
    blind.on_lead(lead, NOW)
    assert not blind.step(NOW).report.fallback     # not told: the tracker keeps it off


def test_the_contract_finds_the_first_overlap_within_the_prediction():
    limits = PlannerLimits()
    t = NOW + 0.1 * np.arange(100)
    plan = Trajectory.from_arrays(t, 8.0 * (t - NOW), np.full(100, 8.0), np.zeros(100), NOW)
    lead = predict(20.0, 4.0, 0.0, 4.6, NOW, horizon_s=3.0)   # met at t = 5 s: beyond it
    assert lead_overlap(plan, lead, horizon_s=10.0) is None
    lead = predict(20.0, 4.0, 0.0, 4.6, NOW, horizon_s=8.0)
    assert lead_overlap(plan, lead, horizon_s=10.0) == pytest.approx(NOW + 5.1)
    # the contract looks LEAD_HORIZON_S (3 s) ahead: what the tracker follows before the
    # next plans; beyond, a planner may know better than a constant-acceleration prediction
    assert PlanContract(limits).problem(plan, NOW, None, lead) == ''
    near = predict(12.0, 4.0, 0.0, 4.6, NOW, horizon_s=8.0)   # met at t = 3 s
    assert lead_overlap(plan, near) is None and lead_overlap(plan, near, 3.2) is not None
    near = predict(10.0, 4.0, 0.0, 4.6, NOW, horizon_s=8.0)   # met at t = 2.5 s
    assert PlanContract(limits).problem(plan, NOW, None, near).startswith(INTO_LEAD)


@pytest.mark.parametrize('lead_v, lead_a', [(0.0, 0.0), (4.0, 0.0), (8.0, -2.0), (10.0, 0.0)])
def test_the_stop_and_go_driver_follows_the_lead_without_reaching_it(lead_v, lead_a):
    planner = StopAndGoPlanner()
    planner.configure(StopAndGoPlanner.default_params())
    view = SignalView(reference_spat(t0=NOW - 40.0, stamp=NOW))   # green now
    from eco_common.trajectory import EgoState
    # 8 m/s with 25 m to a standing lead: a stop behind it fits a_min (-2 m/s²)
    ego = EgoState(20.0, 8.0, 0.0, NOW)
    lead = predict(45.0, lead_v, lead_a, 4.6, NOW, horizon_s=30.0)
    plan = planner.plan(ego, view, NOW, lead=lead)
    gap = lead.positions(plan.t) - plan.s
    inside = plan.t <= lead.end_time
    assert gap[inside].min() > 0.0
    assert PlanContract(planner.limits).problem(plan, NOW, view, lead) == ''
    if lead_v == 0.0:
        assert gap[inside][-1] == pytest.approx(FOLLOW_MIN_GAP_M, abs=1.0)   # queued behind


def test_the_cycle_assumes_a_silent_lead_braking_at_its_limit(plugins):
    cycle = _cycle('aware')
    cycle.on_lead(predict(60.0, 8.0, 0.0, 4.6, NOW), NOW)
    cycle.on_odom(20.0, 8.0, NOW + 1.0, NOW + 1.0)
    cycle.step(NOW + 1.0)
    _name, given = plugins.SEEN[-1]
    assert cycle.leads.assumed(NOW + 1.0).status == LOST
    assert given.stamp == NOW and given.a[0] < 0          # the phantom, not None


def test_the_front_door_check_fails_a_plugin_told_of_the_lead_that_plans_into_it(plugins):
    from eco_planner_pkg.checks import check_plugin
    lead = {r.name: r for r in check_plugin('aware')}['lead']
    assert lead.ok is False and 'into_lead' in lead.detail, lead
    blind = {r.name: r for r in check_plugin('oldstyle')}['lead']
    assert blind.ok is None and "gap layer" in blind.detail
