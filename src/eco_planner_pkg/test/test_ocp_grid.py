"""The optimization planner's time grid (ocp.grid_steps): the uniform grid is the default,
and a coarse one (fine_steps stages of dt, then coarse_steps-step stages, the phase that
puts a node on the arrival) plans the reference experiment as the uniform one does."""
import dataclasses

import numpy as np
import pytest
from eco_common.fuel import FuelModel
from eco_common.trajectory import EgoState
from eco_planner_pkg.ocp import ArrivalProblem, OcpSettings, OcpTargets, grid_steps
from eco_planner_pkg.plugin_api import PlannerLimits, SignalView
from eco_planner_pkg.registry import load_planner
from eco_planner_pkg.scenarios import reference_spat

LIM = PlannerLimits()
COARSE = {'fine_steps': 30, 'coarse_steps': 5}


def test_the_default_grid_is_uniform_over_the_horizon():
    planner = load_planner('optimization', {})
    p = planner.problem
    assert p.uniform and p.N == p.steps == 360
    assert np.array_equal(p.node_steps, np.arange(361))
    assert list(planner.problems) == [1]


@pytest.mark.parametrize('phase', [1, 2, 3, 4, 5])
def test_every_phase_has_the_same_stages_and_a_node_on_its_step(phase):
    st = OcpSettings(fine_steps=30, coarse_steps=5)
    steps = grid_steps(st, phase)
    assert steps[0] == 0 and steps[-1] == st.horizon_steps
    assert np.array_equal(steps[:31], np.arange(31)) and steps[31] == 30 + phase
    assert len(steps) == len(grid_steps(st, 1))          # one solver serves every phase
    assert np.all(np.diff(steps) >= 0) and np.max(np.diff(steps)) <= 5


def test_a_shift_by_one_step_lands_on_the_old_nodes():
    st = OcpSettings(fine_steps=30, coarse_steps=5)
    old = ArrivalProblem(LIM, FuelModel(), st, 3)
    new = ArrivalProblem(LIM, FuelModel(), st, 2)   # the arrival one step nearer
    x = np.random.default_rng(1).normal(size=old.nv)
    y = new.shift(x, 1, old)
    s_old, s_new = old.split(x)[0], new.split(y)[0]
    for i, step in enumerate(new.node_steps[:-1]):
        hits = np.nonzero(old.node_steps == step + 1)[0]
        if len(hits):
            assert s_new[i] == s_old[hits[-1]]


def test_node_rounding_keeps_each_target_on_its_safe_side():
    p = ArrivalProblem(LIM, FuelModel(), OcpSettings(fine_steps=30, coarse_steps=5), 5)
    t = OcpTargets(0.0, 5.0, 0.0, 102, 0.0, 5.0, 102, k_clear=103)
    k_arr, k_dep, _, k_clear = p.nodes(t)
    assert p.node_steps[k_arr] >= 102 and p.node_steps[k_dep] >= 102   # never early
    assert k_clear > k_arr                                               # after the arrival


def reference_loop(params):
    planner = load_planner('optimization', params)
    view = SignalView(reference_spat())
    ego, calls = EgoState(0.0, 5.0, 0.0, 0.0), []
    for c in range(600):
        now = round(c * LIM.dt, 9)
        plan = planner.plan(ego, view, now)
        calls.append((now, plan.meta))
        ego = plan.sample(now + LIM.dt)
        if ego.s >= LIM.exit_s:
            break
    return calls, planner


def test_a_coarse_grid_plans_the_reference_experiment_as_the_uniform_one():
    # Measured (2026-12-24): every call's planned arrival the same, planned fuel within
    # 0.19 % (median 0.08 %), 0 fallbacks, the same number of calls to the exit.
    uniform, _ = reference_loop({'deadline_ms': 2000.0})
    coarse, planner = reference_loop(dict(COARSE, deadline_ms=2000.0))
    assert planner.problem.N < 100 and len(planner.problems) == 5
    assert len(coarse) == len(uniform)
    green = reference_spat().groups[0].events[1].start
    worst = 0.0
    for (now, a), (_, b) in zip(uniform, coarse, strict=True):
        assert not b['fallback'], (now, b['status'])
        if a['t_arrival'] is not None:
            assert b['t_arrival'] == pytest.approx(a['t_arrival'], abs=1e-5), now
            assert b['t_arrival'] >= green - 1e-6
        worst = max(worst, abs(b['fuel'] - a['fuel']) / a['fuel'])
    assert worst < 0.0025


def test_the_convexity_check_judges_the_longest_stage():
    # eta - theta T / 2 > 0 must hold for the longest stage T, not only for dt
    load_planner('optimization', {'theta': 0.001})
    with pytest.raises(ValueError, match='non-convex'):
        load_planner('optimization', {'theta': 0.001, 'fine_steps': 30, 'coarse_steps': 10})
    assert dataclasses.fields(OcpSettings)[-1].name == 'coarse_steps'
