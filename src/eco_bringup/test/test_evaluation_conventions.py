"""eco-eval's window end, conventions and conditioning on a real scenario-1 lockstep run."""
from __future__ import annotations

import pytest
from eco_bringup.sim.lockstep import LockstepConfig, run_lockstep, to_run_data
from eco_eval.evaluate import EvalOptions, evaluate_run
from eco_eval.metrics import DIRECTION

from eco_eval import report as rep


@pytest.fixture(scope='module')
def scenario1():
    result = run_lockstep(LockstepConfig.from_card({'planner': {'plugin': 'optimization'}}),
                          evaluate=False)
    return to_run_data(result)


def _green_onset(run, t0):
    doc = run.spat[-1][1]
    return min(e.start for e in doc.group().events if e.state == 'green' and e.start > t0)


def test_end_at_the_stop_line_keeps_the_benchmarks_wait_at_the_red(scenario1):
    for end_s in (160.0, 100.0, 190.0):
        r = evaluate_run(scenario1, EvalOptions(end_s=end_s))
        assert r.benchmark.complete and r.executed.complete
    r = evaluate_run(scenario1, EvalOptions(end_s=160.0))
    green = _green_onset(scenario1, r.executed.t_start) - r.executed.t_start
    # J^B stands at the line through the red: it passes the end point when the green comes
    assert r.benchmark.t_pass >= green - 1e-6
    assert r.benchmark.stops == 1
    # the idle fuel of the wait is in E(J^B): at least alpha per second of the window
    assert r.benchmark.energy >= 0.15 * r.benchmark.t_pass
    full = evaluate_run(scenario1, EvalOptions())
    assert full.benchmark.utility < full.executed.utility


def test_paper_convention_gives_no_g_where_its_plans_promise_no_gain(scenario1):
    """Fuel only, to the stop line: the stitched plans promise slightly less than the
    benchmark (Σ U(J*) − U(J^B) ≈ −0.016), where the ratio read G = 1.083, "above 1", for
    a run worse than the benchmark. It is undefined, with the reason, in every output."""
    r = evaluate_run(scenario1, EvalOptions(convention='paper'))
    assert r.config.weights.w_time == 0.0 and r.config.s_end == 160.0
    g = r.indicators[0]
    assert g.name == 'G' and g.value is None and 'promise no gain' in g.reason
    text = rep.markdown_report(r)
    assert f'G undefined: {g.reason}' in text and DIRECTION in text and '`paper`' in text
    assert 'G undefined' in rep.markdown_table([r])
    assert rep.report_dict(r)['indicators']['G']['value'] is None
    bench = evaluate_run(scenario1, EvalOptions())
    assert not bench.indicators[0].ill_conditioned and bench.convention == 'bench'
    assert bench.indicators[0].value is not None
    assert rep.report_dict(bench)['direction'] == DIRECTION


def test_plan_consistency_is_reported(scenario1):
    r = evaluate_run(scenario1, EvalOptions())
    c = r.consistency
    assert c.n > 100 and 0.0 <= c.p95_m <= c.max_m
    assert rep.report_dict(r)['plan_consistency']['p95_m'] == pytest.approx(c.p95_m)
