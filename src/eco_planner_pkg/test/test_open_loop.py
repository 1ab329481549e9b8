"""Scenarios 1 to 4 of the resilience campaign, open loop with perfect tracking.

The actuated red extension (0, 2, 4, 6 s) is published as a new SPaT revision when the
vehicle reaches a detector 60 m upstream of the stop line (s = 100 m) — "as the vehicle
arrives" — early enough for a jerk-limited vehicle to react.
"""
import numpy as np
import pytest
from eco_common.trajectory import EgoState
from eco_planner_pkg.openloop import bound_problems, run_open_loop
from eco_planner_pkg.plugin_api import PlannerLimits, SignalView
from eco_planner_pkg.registry import load_planner
from eco_planner_pkg.scenarios import RED, reference_spat, restamped

LIM = PlannerLimits()
DETECTOR_S = 100.0
PLUGINS = ('stop_and_go', 'analytical', 'optimization')
# unit tests must not depend on machine load: a generous deadline here; the deadline
# fallback itself is tested in test_optimization.py
PARAMS = {'optimization': {'deadline_ms': 2000.0}}


@pytest.fixture(scope='module')
def planners():
    return {name: load_planner(name, PARAMS.get(name, {})) for name in PLUGINS}


def scenario(extension: float):
    base = reference_spat()
    extended = reference_spat(red_extension=extension, revision=1)
    revealed = []

    def view_at(now, ego):
        if extension > 0 and (revealed or ego.s >= DETECTOR_S):
            if not revealed:
                revealed.append(now)
            return SignalView(restamped(extended, now))
        return SignalView(restamped(base, now))
    return view_at, extended, revealed


@pytest.mark.parametrize('extension', [0.0, 2.0, 4.0, 6.0], ids=lambda e: f'ext{e:g}s')
@pytest.mark.parametrize('name', PLUGINS)
def test_scenario(planners, name, extension):
    planner = planners[name]
    planner.reset()
    view_at, final_doc, revealed = scenario(extension)
    run = run_open_loop(planner, view_at, EgoState(0.0, 5.0, 0.0, 0.0), LIM)
    t, s, v, a = run.arrays()
    assert s[-1] >= LIM.exit_s, 'the vehicle must clear the intersection'
    # cubic replans jump in a by construction (METHOD.md); the other two are jerk-limited
    assert bound_problems(t, s, v, a, LIM, check_jerk=name != 'analytical') == []
    t_cross = run.crossing_time(LIM.stop_line)
    assert t_cross is not None
    assert SignalView(final_doc).phase_at(t_cross) == 'green', f'crossed at {t_cross:.2f}'
    assert t_cross >= RED + extension - 1e-6
    if extension:
        assert revealed, 'the extension was never revealed'
    for plan in run.plans:
        assert np.all(np.isfinite(plan.s)) and np.all(np.isfinite(plan.v))
        assert plan.t[0] == plan.stamp
        np.testing.assert_allclose(np.diff(plan.t), LIM.dt, atol=1e-9)
    if name == 'optimization':
        fallbacks = [p.meta['status'] for p in run.plans if p.meta['fallback']]
        assert not fallbacks, fallbacks[:3]


@pytest.mark.parametrize('name', PLUGINS)
def test_entering_at_the_end_of_green_stops_for_the_red(planners, name):
    """At 10 m/s with 9.9 s of green left the line is 16 s away: stop, go at the next green."""
    planner = planners[name]
    planner.reset()
    doc = reference_spat(t0=-80.0)                      # green until 9.9 s, red from 13.1 s
    run = run_open_loop(planner, lambda now, ego: SignalView(restamped(doc, now)),
                        EgoState(0.0, 10.0, 0.0, 0.0), LIM)
    t, s, v, a = run.arrays()
    assert bound_problems(t, s, v, a, LIM, check_jerk=name != 'analytical') == []
    t_cross = run.crossing_time(LIM.stop_line)
    assert t_cross >= -80.0 + 93.1 + RED - 1e-6           # not before the next green (47.9 s)
    assert SignalView(doc).phase_at(t_cross) == 'green'
    if name == 'optimization':
        assert not [p for p in run.plans if p.meta['fallback']]


def test_eco_planners_use_less_fuel_than_stop_and_go(planners):
    from eco_common.fuel import FuelModel
    fuel = {}
    for name in PLUGINS:
        planners[name].reset()
        view_at, _, _ = scenario(0.0)
        t, s, v, a = run_open_loop(planners[name], view_at, EgoState(0.0, 5.0, 0.0, 0.0),
                                   LIM).arrays()
        fuel[name] = FuelModel().energy(t, v, a)
    assert fuel['optimization'] < fuel['stop_and_go']
    assert fuel['analytical'] < fuel['stop_and_go']


def test_green_start_margin_moves_the_first_window_and_nothing_else():
    doc = reference_spat()
    plain, margined = SignalView(doc), SignalView(doc, green_start_margin=0.3)
    first_plain, first_margined = next(plain.windows()), next(margined.windows())
    assert first_margined.start == pytest.approx(first_plain.start + 0.3)
    assert first_margined.end == first_plain.end
    assert margined.phase_at(RED + 0.1) != 'green' and plain.phase_at(RED + 0.1) == 'green'
    assert margined.phase_at(RED + 0.31) == 'green'


@pytest.mark.parametrize('extension', [0.0, 4.0], ids=lambda e: f'ext{e:g}s')
@pytest.mark.parametrize('name', ('analytical', 'optimization'))
def test_eco_plans_cross_no_earlier_than_the_margin_after_green(planners, name, extension):
    # Without the margin the eco plans aim at the first instant of green, which a tracking
    # lead of a few cm turns into a crossing on red (found by eco-sweep in lockstep runs).
    margin = 0.3
    planner = planners[name]
    planner.reset()
    base, extended = reference_spat(), reference_spat(red_extension=extension, revision=1)

    def view_at(now, ego):
        doc = extended if extension and ego.s >= DETECTOR_S else base
        return SignalView(restamped(doc, now), green_start_margin=margin)
    run = run_open_loop(planner, view_at, EgoState(0.0, 5.0, 0.0, 0.0), LIM)
    t_cross = run.crossing_time(LIM.stop_line)
    assert t_cross is not None and t_cross >= RED + extension + margin - LIM.dt
