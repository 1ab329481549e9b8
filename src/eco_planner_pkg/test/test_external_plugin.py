"""plugins.external: the latest plan of an out-of-process planner, resampled onto the
cycle's grid, checked by the contract like any plugin's; none, or a stale one, is the
bench's fallback with the reason."""
import numpy as np
import pytest
from eco_common.trajectory import Trajectory
from eco_planner_pkg.cycle import make_planner_cycle
from eco_planner_pkg.scenarios import reference_spat
from eco_planner_pkg.status import fallback_cause


def _cycle():
    cycle = make_planner_cycle({'planner': 'external'})
    cycle.on_spat(reference_spat(t0=60.0, stamp=100.0), 100.0)  # green from 94.8 s on
    cycle.on_odom(150.0, 10.0, 100.0, 100.0)
    return cycle


def _offered(stamp: float, n: int = 100, v: float = 10.0) -> Trajectory:
    t = stamp + 0.1 * np.arange(n)
    return Trajectory.from_arrays(t, 150.0 + v * (t - stamp), np.full(n, v), np.zeros(n),
                                  stamp, 'theirs')


def test_without_a_plan_yet_the_bench_falls_back_and_says_why():
    result = _cycle().step(100.0)
    assert fallback_cause(result.report.status) == 'planner_exception'
    assert 'no plan from the external planner yet' in result.exception


def test_the_latest_plan_is_resampled_from_now_and_published():
    cycle = _cycle()
    cycle.plugin.offer(_offered(99.96))
    result = cycle.step(100.0)
    assert not result.report.fallback, result.report.status
    plan = result.plan
    assert plan.t[0] == pytest.approx(100.0) and np.allclose(np.diff(plan.t), 0.1)
    assert plan.s[0] == pytest.approx(150.4)   # 40 ms along the offered plan


def test_a_stale_or_broken_plan_is_replaced():
    cycle = _cycle()
    cycle.plugin.offer(_offered(99.0))
    stale = cycle.step(100.0)
    assert 'latest plan is 1.00 s old' in stale.exception
    cycle.plugin.offer(_offered(99.98, v=14.0))   # over v_max
    too_fast = cycle.step(100.0)
    assert fallback_cause(too_fast.report.status) == 'contract'
    assert 'limits(v 14.00' in too_fast.report.status
