"""The plan contract and the bench's fallback: what a plugin returns is checked before it
can move the car. Five faults from a plugin the bench did not write ("faulty", installed
as a real distribution), each replaced by the bench's stop-and-go plan with its cause."""
from __future__ import annotations

import importlib

import numpy as np
import pytest
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
from eco_common.trajectory import Trajectory
from eco_planner_pkg.contract import PlanContract, crossing_time
from eco_planner_pkg.cycle import make_planner_cycle
from eco_planner_pkg.plugin_api import PlannerLimits, SignalView
from eco_planner_pkg.status import (
    FALLBACK_BY_BENCH,
    FALLBACK_BY_PLUGIN,
    fallback_cause,
    report_values,
)
from eco_planner_pkg.testing import write_plugin_distribution

NOW = 1000.0
LIMITS = PlannerLimits()

# One third-party plugin with a fault chosen by its parameter; `nan` writes into the
# arrays after the Trajectory constructor has checked them.
FAULTY = '''
import time
import numpy as np
from eco_common.params import ParamSpec
from eco_common.trajectory import Trajectory
from eco_planner_pkg.plugin_api import PlannerPlugin

CLOCK = [0.0]

class Faulty(PlannerPlugin):
    name = "faulty"
    parameters = (ParamSpec("fault", "none", "which fault", read_only=True,
                            choices=("none", "raise", "nan", "slow", "red", "short",
                                     "flagged")),)

    def configure(self, params):
        self._apply_params(params)

    def reset(self):
        pass

    def plan(self, ego, signal, now):
        fault = self.params["fault"]
        if fault == "raise":
            raise RuntimeError("boom")
        if fault == "slow":
            CLOCK[0] += 2.0  # the cycle's clock: a 2 s call
        n = 2 if fault == "short" else 400
        t = now + self.limits.dt * np.arange(n)
        v = np.full(n, min(ego.v, self.limits.v_exp))  # cruise, whatever the light says
        # "flagged": a plan the plugin itself marks as its fallback (as the optimization
        # planner does after a late solve)
        flags = ({"fallback": True, "status": "fallback:deadline(30.0ms)"}
                 if fault == "flagged" else {})
        traj = Trajectory.from_arrays(t, ego.s + v * (t - now), v, np.zeros(n), now, self.name,
                                      **flags)
        if fault == "nan":
            traj.s[5] = float("nan")
        return traj
'''


@pytest.fixture
def faulty(tmp_path, monkeypatch):
    write_plugin_distribution(tmp_path, 'eco_faulty_planner', FAULTY,
                              {'faulty': 'eco_faulty_planner:Faulty'})
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module('eco_faulty_planner')  # installed just above
    module.CLOCK[0] = 0.0
    return module


def _document(now: float, *events: SignalEvent) -> SpatDocument:
    return SpatDocument(1, 1, now, LIMITS.stop_line, (SignalGroup(1, events),))


def _red_document(now: float) -> SpatDocument:
    """Red from now for 30 s, then green: a car at 10 m/s 60 m out must stop."""
    return _document(now, SignalEvent('red', now - 5.0, now + 30.0, now + 30.0, now + 30.0),
                     SignalEvent('green', now + 30.0, now + 90.0, now + 90.0, now + 90.0))


def _cycle(fault: str, faulty_module, doc: SpatDocument | None = None):
    cycle = make_planner_cycle({'planner': 'faulty', 'faulty.fault': fault})
    cycle._clock = lambda: faulty_module.CLOCK[0]
    cycle.on_spat(doc or _red_document(NOW), NOW)
    cycle.on_odom(100.0, 10.0, NOW, NOW)
    return cycle


@pytest.mark.parametrize(('fault', 'cause'), [
    ('raise', 'planner_exception'), ('nan', 'contract'), ('slow', 'deadline'),
    ('red', 'contract'), ('short', 'contract')])
def test_each_fault_is_replaced_by_the_bench_fallback_that_stops_for_red(faulty, fault, cause):
    result = _cycle(fault, faulty).step(NOW)
    report, plan = result.report, result.plan
    assert report.fallback and fallback_cause(report.status) == cause, report.status
    assert report.plugin == 'faulty' and report.level == 1  # WARN: the run goes on
    assert report.fallback_by == FALLBACK_BY_BENCH
    # the bench's own plan: the stop-and-go benchmark stops before the line under red
    assert plan is not None and plan.meta['fallback'] is True
    crossing = crossing_time(plan, LIMITS.stop_line)
    assert crossing is None or crossing >= NOW + 30.0  # not before the green
    assert PlanContract(LIMITS).problem(plan, NOW, _view(NOW)) == ''
    if fault == 'raise':
        assert result.exception == 'RuntimeError: boom'


def test_a_plugin_that_keeps_the_contract_is_published_as_it_is(faulty):
    green = _document(NOW, SignalEvent('green', NOW - 1.0, NOW + 60.0, NOW + 60.0,
                                       NOW + 60.0))
    cycle = _cycle('none', faulty, green)
    result = cycle.step(NOW)
    assert not result.report.fallback and result.plan.planner == 'faulty'
    assert result.report.fallback_by == '' and report_values(result.report)['fallback_by'] == ''


def test_a_fallback_the_plugin_flags_itself_is_told_apart_from_the_bench_s(faulty):
    """Both read 'fallback:deadline(…)'; fallback_by says whose plan it was."""
    green = _document(NOW, SignalEvent('green', NOW - 1.0, NOW + 60.0, NOW + 60.0,
                                       NOW + 60.0))
    own = _cycle('flagged', faulty, green).step(NOW).report
    bench = _cycle('slow', faulty, green).step(NOW).report
    assert own.fallback and bench.fallback
    assert fallback_cause(own.status) == fallback_cause(bench.status) == 'deadline'
    assert (own.fallback_by, bench.fallback_by) == (FALLBACK_BY_PLUGIN, FALLBACK_BY_BENCH)
    assert report_values(own)['fallback_by'] == 'plugin'


def _view(now: float) -> SignalView:
    return SignalView(_red_document(now), None)


def _plan(n=60, v=5.0, a=0.0, start=NOW, dt=LIMITS.dt, s0=0.0) -> Trajectory:
    t = start + dt * np.arange(n)
    return Trajectory.from_arrays(t, s0 + v * (t - start), np.full(n, v), np.full(n, a), NOW)


@pytest.mark.parametrize(('plan', 'broken'), [
    ('not a plan', 'not_a_trajectory(str)'),
    (_plan(n=1), 'too_short(1 sample)'),
    (_plan(start=NOW + 0.5), 'start(+0.500s from the call)'),
    (_plan(dt=0.2), 'step(0.200s, declared 0.1s)'),
    (_plan(n=10), 'horizon(0.90s, needs 2s or the exit point)'),
    (_plan(v=12.0), 'limits(v 12.00 > v_max 11)'),
    (_plan(a=2.5), 'limits(a 2.50 > a_max 2)'),
    (_plan(a=-3.0), 'limits(a -3.00 < a_min -2)'),
])
def test_each_rule_names_what_it_found(plan, broken):
    assert PlanContract(LIMITS).problem(plan, NOW) == broken


def test_a_plan_that_reaches_the_exit_needs_no_longer_horizon():
    assert PlanContract(LIMITS).problem(_plan(n=10, s0=LIMITS.exit_s - 1.0), NOW) == ''


def test_crossing_the_line_is_judged_by_the_signal_view():
    through = _plan(n=200, v=10.0, s0=100.0)  # at the line 6 s after the call, in red
    assert crossing_time(through, LIMITS.stop_line) == pytest.approx(NOW + 6.0)
    assert PlanContract(LIMITS).problem(through, NOW, _view(NOW)).startswith(
        'crosses_on_stop(red at the line 6.0s')
    assert PlanContract(LIMITS).problem(through, NOW, SignalView.unavailable()).startswith(
        'crosses_on_stop(unknown')  # no SPaT: stop
    past = _plan(n=60, v=10.0, s0=LIMITS.stop_line + 1.0)  # already beyond the line
    assert PlanContract(LIMITS).problem(past, NOW, _view(NOW)) == ''


def test_fallback_causes_are_parsed_in_one_place():
    assert fallback_cause('fallback:deadline(35.1ms)') == 'deadline'
    assert fallback_cause('fallback:contract:limits(v 12 > v_max 11);spat_stale') == 'contract'
    assert fallback_cause('fallback:solver_failed(2)') == 'solver_failed'
    assert fallback_cause('ok') == ''


def _faulty_plugin(fault: str):
    from eco_planner_pkg.registry import load_planner
    return load_planner('faulty', {'fault': fault})


def test_the_bench_fallback_is_checked_too_and_a_bounded_stop_is_the_last_resort(faulty):
    """A fallback that drives through the red (here a faulty one put in its place) is not
    published: a bounded stop at the line is, and the status says the fallback broke."""
    from eco_planner_pkg.cycle import CycleSettings, PlannerCycle
    from eco_planner_pkg.status import fallback_broke
    cycle = PlannerCycle(_faulty_plugin('raise'), 'faulty', CycleSettings(),
                         fallback=_faulty_plugin('none'))
    cycle.on_spat(_red_document(NOW), NOW)
    cycle.on_odom(100.0, 10.0, NOW, NOW)
    result = cycle.step(NOW)
    status = result.report.status
    assert status.startswith('fallback:planner_exception;fallback_broke:crosses_on_stop')
    assert fallback_broke(status) and not fallback_broke('fallback:deadline(90ms)')
    assert 'a bounded stop at the line' in result.report.message
    plan = result.plan
    assert crossing_time(plan, LIMITS.stop_line) is None
    assert plan.v[-1] == 0.0 and plan.s[-1] <= LIMITS.stop_line + 1e-6
    assert PlanContract(LIMITS).problem(plan, NOW, _view(NOW)) == ''


def test_a_fallback_that_cannot_stop_before_the_line_drives_through_it_flagged(faulty):
    """The dilemma: 10 m/s, 2 m before the line: no stop ends before it, so the bench's
    fallback's crossing is published (flagged), not a stop in the middle of the junction."""
    cycle = make_planner_cycle({'planner': 'faulty', 'faulty.fault': 'raise'})
    cycle.on_spat(_red_document(NOW), NOW)
    cycle.on_odom(LIMITS.stop_line - 2.0, 10.0, NOW, NOW)
    result = cycle.step(NOW)
    assert result.report.status.startswith(
        'fallback:planner_exception;fallback_broke:crosses_on_stop')
    assert result.plan.planner == 'stop_and_go'
    assert crossing_time(result.plan, LIMITS.stop_line) is not None
