import numpy as np
import pytest
from eco_common.crossing import crossing_time
from eco_common.trajectory import EgoState
from eco_planner_pkg.openloop import bound_problems
from eco_planner_pkg.plugin_api import PlannerLimits
from eco_planner_pkg.plugins.stop_and_go import simulate_benchmark
from eco_planner_pkg.scenarios import reference_spat, restamped

LIM = PlannerLimits()
START = EgoState(0.0, 5.0, 0.0, 0.0)


def test_benchmark_stops_on_red_and_goes_on_green():
    jb = simulate_benchmark([(0.0, reference_spat())], START, 190.0, LIM)
    assert jb.s[-1] >= 190.0
    assert bound_problems(jb.t, jb.s, jb.v, jb.a, LIM) == []
    before_green = jb.t < 34.8
    assert jb.s[before_green].max() <= 160.0 + 1e-9
    # it cruised at v_exp, then stood at the line
    assert jb.v.max() == pytest.approx(10.0, abs=1e-6)
    standing = (jb.v < 1e-9) & (jb.t > 25.0) & (jb.t < 34.8)
    assert standing.any() and np.allclose(jb.s[standing], 160.0, atol=1e-6)
    assert crossing_time(jb.t, jb.s, 160.0) == pytest.approx(34.8, abs=0.11)
    assert jb.meta['case'] == 'stop' and not jb.meta['fallback']


def test_benchmark_respects_a_recorded_red_extension():
    base = reference_spat()
    extended = reference_spat(red_extension=6.0, revision=1)
    timeline = [(0.1 * k, restamped(base, 0.1 * k)) for k in range(300)]
    timeline += [(30.0 + 0.1 * k, restamped(extended, 30.0 + 0.1 * k)) for k in range(200)]
    jb = simulate_benchmark(timeline, START, 190.0, LIM)
    assert crossing_time(jb.t, jb.s, 160.0) == pytest.approx(40.8, abs=0.11)
    again = simulate_benchmark(list(reversed(timeline)), START, 190.0, LIM)
    np.testing.assert_array_equal(jb.s, again.s)   # deterministic, order of input irrelevant


def test_benchmark_waits_without_spat_and_goes_at_the_first_document():
    jb = simulate_benchmark([(50.0, reference_spat())], START, 190.0, LIM)
    t_cross = crossing_time(jb.t, jb.s, 160.0)
    assert t_cross == pytest.approx(50.0, abs=0.11)


def test_dark_signal_is_stop_then_proceed():
    from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
    dark = SpatDocument(1, 0, 0.0, 160.0, (SignalGroup(1, (SignalEvent('dark', 0.0, 500.0, 500.0, 500.0),)),))
    jb = simulate_benchmark([(0.0, dark)], EgoState(100.0, 10.0, 0.0, 0.0), 190.0, LIM,
                            stop_dwell=2.0)
    stopped = jb.t[(jb.v < 1e-9) & (np.abs(jb.s - 160.0) < 1e-6)]
    assert len(stopped) >= 20      # stood at the line for the dwell time
    assert jb.s[-1] >= 190.0


@pytest.mark.parametrize('extension', [0.0, 6.0])
def test_offline_benchmark_equals_the_plugin_replanned_with_perfect_tracking(extension):
    """The evaluator's J^B (offline, from recorded SPaT) is what the plugin drives online."""
    from eco_planner_pkg.openloop import run_open_loop
    from eco_planner_pkg.plugin_api import SignalView
    from eco_planner_pkg.registry import load_planner

    base, ext = reference_spat(), reference_spat(red_extension=extension, revision=1)

    def doc_at(t):
        return restamped(ext if extension and t >= 25.0 else base, t)
    online = run_open_loop(load_planner('stop_and_go', {}),
                           lambda now, ego: SignalView(doc_at(now)), START, LIM)
    timeline = [(round(0.1 * k, 9), doc_at(round(0.1 * k, 9))) for k in range(600)]
    offline = simulate_benchmark(timeline, START, 190.0, LIM)
    t, s, v, _ = online.arrays()
    assert len(t) == len(offline.t)
    np.testing.assert_allclose(s, offline.s, atol=1e-9)
    np.testing.assert_allclose(v, offline.v, atol=1e-9)


def _red_for(now: float, seconds: float):
    from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
    end = now + seconds
    return SpatDocument(1, 1, now, LIM.stop_line, (SignalGroup(1, (
        SignalEvent('red', now - 30.0, end, end, end),
        SignalEvent('green', end, now + 90.0, now + 90.0, now + 90.0))),))


@pytest.mark.parametrize('red_left', [1.0, 3.0, 10.0])
def test_the_driver_never_plans_through_a_red_it_can_stop_for(red_left):
    """From standstill or a crawl short of the line (the tracked vehicle stopped short) the
    driver used to accelerate, find the jerk-limited stop too late and brake past the line
    in red (s = 159.5 m, v = 0, red for 3 s more: across 2.3 s later); 2514 of 7413 such
    starts did. Wherever |a_min| can still stop before the line, its plan does not cross
    before the green."""
    from eco_planner_pkg.arrival import physical_start
    from eco_planner_pkg.plugin_api import SignalView
    from eco_planner_pkg.profiles import stop_distance
    from eco_planner_pkg.registry import load_planner
    now = 1000.0
    view = SignalView(_red_for(now, red_left), None)
    planner = load_planner('stop_and_go', {})
    jerk = LIM.jerk
    checked = 0
    for d in np.concatenate([np.linspace(0.005, 2.0, 40), np.linspace(2.0, 60.0, 59)]):
        for v0 in (0.0, 0.1, 0.3, 1.0, 2.0):
            for a0 in (-0.3, 0.0, 0.3):
                v, a = physical_start(v0, a0, LIM)
                if stop_distance(v, a, -LIM.a_min, jerk) > d:
                    continue  # cannot stop before the line at all: not this rule's case
                plan = planner.plan(EgoState(LIM.stop_line - d, v0, a0, now), view, now)
                across = crossing_time(plan.t, plan.s, LIM.stop_line + 0.01, plan.v)
                assert across is None or across >= now + red_left - 1e-6, (d, v0, a0)
                checked += 1
    assert checked > 1000


def test_standing_at_the_line_in_red_it_waits_there():
    from eco_planner_pkg.plugin_api import SignalView
    from eco_planner_pkg.registry import load_planner
    now = 1000.0
    plan = load_planner('stop_and_go', {}).plan(EgoState(LIM.stop_line - 0.25, 0.0, 0.0, now),
                                                SignalView(_red_for(now, 3.0), None), now)
    before_green = plan.t < now + 3.0
    assert np.all(plan.v[before_green] == 0.0)
    assert np.all(plan.s[before_green] == LIM.stop_line - 0.25)


def test_an_accelerating_approach_stops_for_the_red():
    """J^B from 4 m/s at 80 m, red for 34.8 s: the driver, still accelerating when the stop
    had to begin, crossed at 10.4 s in red; the exact stop distance now counts the
    acceleration's ramp-down."""
    jb = simulate_benchmark([(0.0, reference_spat())], EgoState(80.0, 4.0, 0.0, 0.0), 190.0,
                            LIM)
    assert crossing_time(jb.t, jb.s, 160.0, jb.v) >= 34.8 - 1e-6
    assert not jb.meta['fallback']
