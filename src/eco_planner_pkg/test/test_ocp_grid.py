"""The optimization planner's time grid (ocp.grid_steps): the uniform grid is the default,
and a coarse one (fine_steps stages of dt, then coarse_steps-step stages, the phase that
puts a node on the arrival) plans the reference experiment as the uniform one does."""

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


def test_todays_uniform_grid_is_a_parameter_away():
    planner = load_planner('optimization', {'fine_steps': 360, 'coarse_steps': 1})
    p = planner.problem
    assert p.uniform and p.N == p.steps == 360
    assert np.array_equal(p.node_steps, np.arange(361))
    assert list(planner.problems) == [1]
    default = load_planner('optimization', {})
    assert not default.problem.uniform and default.problem.steps == 360
    assert len(default.problems) == 2 * default.settings.coarse_steps - 1


@pytest.mark.parametrize('phase', range(1, 10))
def test_every_phase_has_the_same_stages_and_a_node_on_its_step(phase):
    st = OcpSettings(fine_steps=30, coarse_steps=5)
    steps = grid_steps(st, phase)
    assert steps[0] == 0 and steps[-1] == st.horizon_steps
    assert np.array_equal(steps[:31], np.arange(31)) and steps[31] == 30 + phase
    assert len(steps) == len(grid_steps(st, 1))          # one solver serves every phase
    assert np.min(np.diff(steps)) >= 1 and np.max(np.diff(steps)) <= 2 * 5 - 1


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
    coarse, planner = reference_loop(dict(COARSE, deadline_ms=2000.0))
    uniform, _ = reference_loop({'fine_steps': 360, 'coarse_steps': 1, 'deadline_ms': 2000.0})
    assert planner.problem.N < 100 and len(planner.problems) == 9
    assert len(coarse) == len(uniform)
    green = reference_spat().groups[0].events[1].start
    worst = 0.0
    for (now, a), (_, b) in zip(uniform, coarse, strict=True):
        assert not b['fallback'], (now, b['status'])
        if a['t_arrival'] is not None:
            assert b['t_arrival'] == pytest.approx(a['t_arrival'], abs=1e-5), now
            # never before the green (to 10 µs: the crossing interpolated between samples
            # at the line, 5 µs early in one call, 50 µm)
            assert b['t_arrival'] >= green - 1e-5
        worst = max(worst, abs(b['fuel'] - a['fuel']) / a['fuel'])
    assert worst < 0.0025


def test_the_convex_form_is_the_dt_grids_fuel_on_a_coarse_grid():
    # The objective of a stage of several steps is the dt grid's sum along its motion,
    # with θ v a by its integral less θ dt/2 Σ dt a² (exact on a stage of one step): so
    # the QP's convex form is the fuel of the plan on the dt grid to within θ dt j² terms.
    p = ArrivalProblem(LIM, FuelModel(), OcpSettings(fine_steps=30, coarse_steps=5), 3)
    rng = np.random.default_rng(2)
    j = rng.uniform(-0.5, 0.5, p.N)
    x = np.zeros(p.nv)
    x[p.i_v[0]], x[p.i_a[0]] = 5.0, 0.3
    for k in range(p.N):   # a trajectory of the model: the dynamics rows hold
        x[p.i_j[k]] = j[k]
        x[k * 4 + 4:k * 4 + 7] = p._step_matrices[k] @ x[k * 4:k * 4 + 4]
    assert p.violation(x, np.full(p.nv, -np.inf), np.full(p.nv, np.inf)) < 1e-9
    t = OcpTargets(0.0, 5.0, 0.3, None, 0.0, 0.0, 0, k_track=10 ** 6)   # no tracking
    hessian, g = p.h_g(t)
    v = x[p.i_v]
    convex = (0.5 * x @ hessian @ x - p.settings.w_jerk * np.sum(j ** 2) + g @ x
              + LIM.dt * p.steps * p.fuel.alpha - p.fuel.theta / 2 * v[0] ** 2)
    _, v_dt, a_dt = p.on_dt_grid(x)
    # (5e-5 of the fuel here, with random jerks up to the bound)
    assert convex == pytest.approx(p.planned_fuel(v_dt, a_dt), rel=1e-4)
    assert np.all(np.abs(np.diff(a_dt)) <= 0.5 * LIM.dt + 1e-12)   # the jerk bound holds


def test_the_casadi_graph_is_the_numpy_objective_on_a_coarse_grid():
    from eco_planner_pkg.ocp import _input_function, _target_vector
    p = ArrivalProblem(LIM, FuelModel(), OcpSettings(fine_steps=30, coarse_steps=5), 2)
    fn = _input_function(p)
    for k_track in (0, 33, 150, 10 ** 6):
        t = OcpTargets(0.0, 5.0, 0.3, 200, 4.0, 8.0, 200, k_track=k_track, k_clear=240)
        hessian, g, lb, ub, _ = fn(_target_vector(t, p), np.zeros(p.nv))
        h_np, g_np = p.h_g(t)
        lb_np, ub_np = p.bounds(t)
        np.testing.assert_allclose(hessian.full(), h_np * p.settings.cost_scale, rtol=1e-12)
        np.testing.assert_allclose(g.full().ravel(), g_np * p.settings.cost_scale, rtol=1e-12)
        np.testing.assert_allclose(lb.full().ravel(), lb_np)
        np.testing.assert_allclose(ub.full().ravel(), ub_np)


def test_the_shift_product_is_the_numpy_shift():
    # the warm start's two forms (a CasADi product for the usual phases, numpy otherwise)
    # are one definition: ocp.motion
    from eco_planner_pkg.ocp import shift_matrix
    st = OcpSettings(fine_steps=10, coarse_steps=5)
    x = np.random.default_rng(3).normal(size=ArrivalProblem(LIM, FuelModel(), st, 1).nv)
    for old_phase, new_phase in ((3, 2), (1, 5), (7, 6), (2, 9)):
        old = ArrivalProblem(LIM, FuelModel(), st, old_phase)
        new = ArrivalProblem(LIM, FuelModel(), st, new_phase)
        product = np.asarray(shift_matrix(new, old, 1).full()) @ x
        np.testing.assert_allclose(product, new.shift(x, 1, old), rtol=1e-12, atol=1e-12)
