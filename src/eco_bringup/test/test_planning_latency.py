"""The lockstep charges planning time (run.planning_latency): a plan takes effect after its
computation, under the node's plan_deadline_ms, with the node's causes. Real cycles, real
plugins, the real lockstep; the 'measured' model is driven through the cycle's clock."""
from __future__ import annotations

import pytest
from eco_bringup.node_params import PLANNER
from eco_bringup.sim.latency import PlanningLatency
from eco_bringup.sim.lockstep import LockstepConfig, crossed_on_green, run_lockstep
from eco_bringup.sim.sweep import ROW_COLUMNS, SweepJob, run_job
from eco_planner_pkg.cycle import make_planner_cycle
from eco_planner_pkg.scenarios import reference_spat
from eco_planner_pkg.status import fallback_cause


def _cycle(took_s: float):
    cycle = make_planner_cycle({'planner': 'analytical'})
    clock = [0.0]

    def tick():  # read before and after each plugin call: each call takes `took_s`
        clock[0] += took_s
        return clock[0]
    cycle._clock = tick
    cycle.on_spat(reference_spat(), 0.0)
    return cycle


def test_a_call_past_the_deadline_is_given_up_and_keeps_the_planner_busy():
    cycle = _cycle(took_s=0.25)
    model = PlanningLatency(cycle, 'measured')
    causes = []
    for k in range(5):
        now = 0.1 * k
        cycle.on_odom(10.0 * now, 10.0, now, now)
        at, result = model.cycle_at(now)
        causes.append((round(at - now, 3), result.report.status.split(';')[0]))
    # the node's own: given up at the 80 ms deadline, busy while the 250 ms call runs, then
    # the next call
    assert causes == [(0.08, 'fallback:deadline(80ms)'), (0.0, 'fallback:deadline(busy 100ms)'),
                      (0.0, 'fallback:deadline(busy 200ms)'), (0.08, 'fallback:deadline(80ms)'),
                      (0.0, 'fallback:deadline(busy 100ms)')]


def test_a_call_inside_the_deadline_takes_effect_after_it():
    cycle = _cycle(took_s=0.03)
    cycle.on_odom(0.0, 10.0, 0.0, 0.0)
    at, result = PlanningLatency(cycle, 'measured').cycle_at(0.0)
    assert at == pytest.approx(0.03) and not result.report.fallback
    assert result.report.solve_ms == pytest.approx(30.0)


def _card(latency: str, ms: float = 50.0) -> dict:
    return {'planner': {'plugin': 'analytical'},
            'run': {'planning_latency': latency, 'planning_latency_ms': ms}}


@pytest.mark.slow
def test_a_two_second_planner_looks_like_one_in_the_lockstep():
    result = run_lockstep(LockstepConfig.from_card(_card('fixed', 2000.0)), evaluate=False)
    assert result.latency_model == 'fixed:2000ms'
    planned = [st for _t, st in result.planner_status if not st['status'].startswith('error:')]
    causes = [fallback_cause(st['status']) for st in planned]
    # every published plan is the bench's: given up at the deadline, then busy for 2 s
    assert set(causes) == {'deadline'} and len(causes) > 300
    busy = sum('busy' in st['status'] for st in planned)
    assert busy > 0.9 * len(causes)
    assert result.end_reason == 'exit point reached' and crossed_on_green(result)


@pytest.mark.slow
def test_a_fixed_latency_is_charged_and_repeatable():
    config = LockstepConfig.from_card(_card('fixed', 30.0))
    first = run_lockstep(config, evaluate=False)
    assert not any(st['fallback'] == 'true' for _t, st in first.planner_status)
    # each plan reached the tracker 30 ms after its stamp (3 ticks of 10 ms)
    published = [t for t, st in first.planner_status if not st['status'].startswith('error:')]
    lags = {round(t - plan.stamp, 6) for t, plan in zip(published, first.plans, strict=True)}
    assert lags == {0.03}
    again = run_lockstep(config, evaluate=False)
    assert [p.s.tolist() for p in again.plans] == [p.s.tolist() for p in first.plans]
    # the deadline stays lifted only without a latency model
    assert LockstepConfig.from_card(_card('none')).params[PLANNER]['plan_deadline_ms'] \
        > 1000
    assert config.params[PLANNER]['plan_deadline_ms'] == 80


@pytest.mark.slow
def test_sweep_rows_record_the_model_and_the_deadline_fallbacks():
    assert {'latency_model', 'deadline_fallbacks'} <= set(ROW_COLUMNS)
    card = {**_card('fixed', 120.0), 'name': 'slow'}
    _i, row = run_job(SweepJob(0, 'analytical', None, 1, card))
    assert row['latency_model'] == 'fixed:120ms' and row['error'] == ''
    assert row['deadline_fallbacks'] == row['fallbacks'] > 100
