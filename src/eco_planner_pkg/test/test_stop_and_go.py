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
