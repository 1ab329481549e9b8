import numpy as np
import pytest
from eco_common.crossing import crossing_time
from eco_common.trajectory import EgoState
from eco_planner_pkg.ocp import IpoptBackend, _input_function, _target_vector
from eco_planner_pkg.openloop import bound_problems
from eco_planner_pkg.plugin_api import PlannerLimits, SignalView
from eco_planner_pkg.plugins.optimization import OptimizationPlanner, targets_for
from eco_planner_pkg.registry import load_planner
from eco_planner_pkg.scenarios import reference_spat, restamped

from eco_planner_pkg import arrival as arr

LIM = PlannerLimits()


@pytest.fixture(scope='module')
def planner() -> OptimizationPlanner:
    return load_planner('optimization', {'deadline_ms': 2000.0})


@pytest.fixture(scope='module')
def reference(planner) -> IpoptBackend:
    return IpoptBackend(planner.problem, tol=1e-8)


def targets_of(planner, plan, ego, now):
    return targets_for(plan, ego, now, planner.problem,
                       float(planner.params['arrival_speed_tolerance']),
                       float(planner.params['free_arrival_margin']))


STATES = [  # (now, ego, document)
    (0.0, EgoState(0.0, 5.0, 0.0), reference_spat()),
    (12.0, EgoState(55.0, 4.0, 0.2), reference_spat()),
    (25.0, EgoState(110.0, 6.5, 0.5), reference_spat(red_extension=6.0)),
    (3.0, EgoState(20.0, 10.0, 0.0), reference_spat(t0=3.0, red_extension=6.0)),
    (0.0, EgoState(0.0, 10.0, 0.0), reference_spat(t0=-40.0)),          # green: free arrival
]


@pytest.mark.parametrize('now,ego,doc', STATES)
def test_fuel_within_half_percent_of_tight_ipopt(planner, reference, now, ego, doc):
    view = SignalView(doc)
    plan = arr.plan_arrival(ego, view, LIM, now, with_critical_time=False)
    tg = targets_of(planner, plan, ego, now)
    guess = planner._analytical(ego, view, now, planner.problem.N * LIM.dt)
    warm = planner.problem.guess_from(guess.s, guess.v, guess.a)
    qp = planner.backend.solve(tg, warm)
    ref = reference.solve(tg, warm)
    assert qp.success, qp.status
    assert ref.success, ref.status
    f_qp, f_ref = planner.problem.fuel_of(qp.raw), planner.problem.fuel_of(ref.raw)
    assert abs(f_qp - f_ref) / f_ref <= 0.005
    # and the plans are the same motion, not just the same fuel
    assert np.max(np.abs(qp.s - ref.s)) < 0.5


def test_casadi_inputs_equal_the_numpy_bounds(planner):
    """The per-call CasADi graph builds exactly ArrivalProblem.bounds / h_g."""
    p = planner.problem
    fn = _input_function(p)
    for tg in (targets_of(planner, arr.plan_arrival(e, SignalView(d), LIM, n,
                                                    with_critical_time=False), e, n)
               for n, e, d in STATES):
        H, g, lb, ub, _ = fn(_target_vector(tg, p), np.zeros(p.nv))
        lb_np, ub_np = p.bounds(tg)
        h_np, g_np = p.h_g(tg)
        np.testing.assert_allclose(lb.full().ravel(), lb_np)
        np.testing.assert_allclose(ub.full().ravel(), ub_np)
        np.testing.assert_allclose(H.full(), h_np * p.settings.cost_scale)
        np.testing.assert_allclose(g.full().ravel(), g_np * p.settings.cost_scale)


def test_convex_form_equals_the_original_fuel_along_the_dynamics(planner):
    """dt Σ e(v, a) == dt Σ(α + βv + γv² + (η − θdt/2)a²) + θ/2 (v_N² − v_0²) on today's
    uniform grid (test_ocp_grid.py: the coarse one)."""
    from eco_planner_pkg.ocp import ArrivalProblem, OcpSettings
    p = ArrivalProblem(LIM, planner.fuel, OcpSettings())
    rng = np.random.default_rng(1)
    j = rng.uniform(-0.5, 0.5, p.N)
    a = np.concatenate([[0.3], 0.3 + np.cumsum(j) * LIM.dt])
    v = 5.0 + np.concatenate([[0.0], np.cumsum(a[:-1]) * LIM.dt])
    x = np.zeros(p.nv)
    x[p.i_v], x[p.i_a], x[p.i_j] = v, a, j
    convex = 0.5 * np.sum(p.h_fuel[p.i_v] * v ** 2) + 0.5 * np.sum(p.h_fuel[p.i_a] * a ** 2) \
        + np.sum(p.g_fuel * x) + LIM.dt * p.N * p.fuel.alpha - p.fuel.theta / 2 * v[0] ** 2
    assert convex == pytest.approx(p.fuel_of(x), rel=1e-12)


def test_replan_right_after_a_red_extension(planner):
    planner.reset()
    base, ext = reference_spat(), reference_spat(red_extension=6.0, revision=1)
    ego, now = EgoState(0.0, 5.0, 0.0), 0.0
    while ego.s < 100.0:
        plan = planner.plan(ego, SignalView(restamped(base, now)), now)
        now = round(now + LIM.dt, 9)
        ego = plan.sample(now)
    plan = planner.plan(ego, SignalView(restamped(ext, now)), now)
    assert not plan.meta['fallback'], plan.meta['status']
    # the solver lands on the line to ~1e-8 m (eco_common.crossing: reached to 1 µm), so
    # the interpolated crossing is within 1e-6 s of the red's end, never before it by more
    assert plan.meta['t_arrival'] >= 40.8 - 1e-6
    assert crossing_time(plan.t, plan.s, LIM.stop_line) >= 40.8 - 1e-6
    assert bound_problems(plan.t, plan.s, plan.v, plan.a, LIM) == []


def test_overrun_falls_back_to_the_analytical_plan_and_flags_it():
    tight = load_planner('optimization', {'deadline_ms': 0.1})
    plan = tight.plan(EgoState(0.0, 5.0, 0.0), SignalView(reference_spat()), 0.0)
    assert plan.meta['fallback'] is True
    assert plan.meta['status'].startswith('fallback:deadline')
    assert plan.meta['fallback_case'] == 'cubic'


def test_infeasible_problem_falls_back_and_flags(planner):
    planner.reset()
    # 5 m before the line at 11 m/s with red for 30 s more: no plan can stop in time
    plan = planner.plan(EgoState(155.0, 11.0, 0.0), SignalView(reference_spat()), 5.0)
    assert plan.meta['fallback'] is True and plan.meta['status'].startswith('fallback')
    assert np.all(np.isfinite(plan.s))


def test_solver_is_built_once(planner):
    solver = planner.backend.solver
    planner.reset()
    for k in range(5):
        planner.plan(EgoState(0.5 * k, 5.0, 0.0), SignalView(reference_spat()), 0.1 * k)
    assert planner.backend.solver is solver


def test_unknown_fuel_coefficients_that_break_convexity_fail_configuration():
    with pytest.raises(ValueError, match='non-convex'):
        load_planner('optimization', {'eta': 0.0})


def test_a_waiting_vehicle_is_never_planned_backwards():
    # Found by the property test: warm-started replans of a vehicle standing before a long
    # red gave positions decreasing by ~1e-6 m (solver tolerance on v >= 0).
    from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument
    from eco_common.trajectory import EgoState
    from eco_planner_pkg.plugin_api import SignalView
    from eco_planner_pkg.registry import load_planner
    planner = load_planner('optimization', {'deadline_ms': 2000.0})
    for stale in (True, False):
        planner.reset()
        now = 93.17
        for k in range(30):
            events = (SignalEvent('red', 88.7, 143.9, 147.9, 143.9),
                      SignalEvent('green', 143.9, 199.0, 199.0, 199.0))
            doc = SpatDocument(1, 5, now, 160.0, (SignalGroup(1, events),))
            plan = planner.plan(EgoState(129.7, 5e-324 if k else 0.0, 0.0, now),
                                SignalView(doc, None, False, stale), now)
            assert np.all(np.diff(plan.s) >= 0.0), (stale, k, np.min(np.diff(plan.s)))
            now += 0.1


@pytest.mark.parametrize('v0,a0', [(2.11, -1.45), (1.0, -1.5), (0.4, -2.0), (0.1, LIM.a_min),
                                   (0.02, -0.5)])
def test_braking_to_a_stop_past_the_exit_is_planned_not_a_solver_failure(planner, v0, a0):
    # The soak (a card that does not end on the exit) let the tracker brake the vehicle to
    # its stop past the exit point: HPIPM found no plan with v >= 0 from a deceleration the
    # jerk bound cannot release in time (33 solver_failed(2) in 600 s; the first of the
    # lockstep's 25 at v 2.11 m/s, a -1.45 m/s²). The jerk bound yields near standstill.
    doc = reference_spat(t0=-60.0)
    planner.reset()
    now = 60.0
    ego = EgoState(LIM.exit_s + 3.0, v0, a0, now)
    for k in range(5):
        plan = planner.plan(ego, SignalView(doc), now)
        assert not plan.meta['fallback'], (k, plan.meta['status'])
        assert np.all(plan.v >= 0.0) and plan.s[0] == ego.s
        now = round(now + LIM.dt, 9)
        ego = plan.sample(now)
