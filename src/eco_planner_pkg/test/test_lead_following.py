"""The vehicle ahead in the planners (API 3): the shared earliest arrival behind a lead, the
optimization QP's car-following rows (real HPIPM and IPOPT solves) and the analytical
planner's cap. The rule: s_ego(t) <= s_lead(t) - (d0 + h v(t))."""
import casadi as ca
import numpy as np
import pytest
from eco_common.crossing import crossing_time
from eco_common.lead import (
    DEFAULT_LENGTH_M,
    FOLLOW_MIN_GAP_M,
    FOLLOW_TIME_GAP_S,
    LeadPrediction,
    predict,
)
from eco_common.trajectory import EgoState
from eco_planner_pkg.ocp import NU, NX, IpoptBackend, _target_vector, release_loss
from eco_planner_pkg.plugin_api import PlannerLimits, SignalView, takes_lead
from eco_planner_pkg.plugins.optimization import OptimizationPlanner, targets_for
from eco_planner_pkg.registry import load_planner
from eco_planner_pkg.scenarios import reference_spat
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from eco_planner_pkg import arrival as arr

LIM = PlannerLimits()
VIEW = SignalView(reference_spat(), green_start_margin=0.3)   # red until 34.8 s
D0, H = FOLLOW_MIN_GAP_M, FOLLOW_TIME_GAP_S
QUEUE_REAR = LIM.stop_line - DEFAULT_LENGTH_M - 0.5            # first car, 0.5 m short
START = EgoState(0.0, 5.0, 0.0)

LEADS = {  # (now, ego, lead): the ego keeps the rule at the start in all of them
    'slow lead': (0.0, START, predict(30.0, 4.0, 0.0, DEFAULT_LENGTH_M, 0.0)),
    'lead braking at 4 m/s² to a stop': (0.0, START,
                                          predict(30.0, 5.0, -4.0, DEFAULT_LENGTH_M, 0.0)),
    'queue standing at the line': (0.0, START,
                                   predict(QUEUE_REAR, 0.0, 0.0, DEFAULT_LENGTH_M, 0.0)),
    'queue, ego mid-approach': (20.0, EgoState(100.0, 6.0, 0.0),
                                predict(QUEUE_REAR, 0.0, 0.0, DEFAULT_LENGTH_M, 20.0)),
    'slow lead on a green': (0.0, EgoState(0.0, 10.0, 0.0),
                             predict(40.0, 6.0, 0.0, DEFAULT_LENGTH_M, 0.0)),
}
GREEN = SignalView(reference_spat(t0=-40.0))
CUT_IN = (0.0, START, predict(5.0, 4.0, 0.0, DEFAULT_LENGTH_M, 0.0))   # 5 m < d0 + h v


def view_of(name):
    return GREEN if 'green' in name else VIEW


@pytest.fixture(scope='module')
def planner() -> OptimizationPlanner:
    return load_planner('optimization', {'deadline_ms': 2000.0})


@pytest.fixture(scope='module')
def analytical():
    return load_planner('analytical', {})


def rule_excess(plan, ahead: arr.ExpectedLead) -> np.ndarray:
    """s + h v - (s_lead - d0) per sample: > 0 is closer than the rule."""
    return plan.s + H * plan.v - (ahead.positions(plan.t) - D0)


def test_both_planners_are_told_of_the_lead(planner, analytical):
    assert planner.api_version == 3 and analytical.api_version == 3
    assert takes_lead(planner) and takes_lead(analytical)


# ----------------------------------------------------------------- earliest arrival

def test_earliest_arrival_behind_a_queue_is_its_discharge():
    """A car standing first at the red line: it leaves QUEUE_START_DELAY_S after the green,
    accelerates at QUEUE_DISCHARGE_ACCEL, and the ego may be at the line once the car's
    rear is d0 + h v past it (v the lead's speed then, the ego's own v_e at most)."""
    lead = predict(QUEUE_REAR, 0.0, 0.0, DEFAULT_LENGTH_M, 0.0)
    ahead = arr.expected_lead(lead, VIEW, LIM)
    green = 34.8 + 0.3
    assert ahead.queue_position == 1
    assert ahead.discharge_at == pytest.approx(green + arr.QUEUE_START_DELAY_S)
    t, v_allowed = arr.earliest_behind_lead(ahead, LIM, 0.0, v_cross=10.0)
    # closed form: s = rear + a τ²/2, v = a τ; rear + a τ²/2 >= line + d0 + h a τ
    a = arr.QUEUE_DISCHARGE_ACCEL
    need = LIM.stop_line + D0 - QUEUE_REAR
    tau = (H * a + np.sqrt((H * a) ** 2 + 2 * a * need)) / a
    assert t == pytest.approx(ahead.discharge_at + tau, abs=LIM.dt + 1e-9)
    assert t >= ahead.discharge_at + tau - 1e-9          # the grid rounds up, never early
    assert v_allowed >= a * tau - 1e-6
    # it is the arrival plan_arrival takes: no earlier than that, in the first green
    plan = arr.plan_arrival(START, VIEW, LIM, 0.0, lead=lead)
    assert plan.t_lead == t and plan.t_p >= t and plan.window.start == pytest.approx(green)


def test_a_queue_discharges_position_by_position():
    third = LIM.stop_line - 2 * arr.QUEUE_SPACING_M - DEFAULT_LENGTH_M - 0.5
    ahead = arr.expected_lead(predict(third, 0.0, 0.0, DEFAULT_LENGTH_M, 0.0), VIEW, LIM)
    assert ahead.queue_position == 3
    assert ahead.discharge_at == pytest.approx(35.1 + 3 * arr.QUEUE_START_DELAY_S)


def test_a_standing_lead_that_cannot_be_a_queue_never_leaves():
    # a lost lead's phantom is assumed stopped for good; so is any queue without SPaT
    lost = predict(QUEUE_REAR, 0.0, 0.0, DEFAULT_LENGTH_M, 0.0, source='perception:lost')
    for lead, view in ((lost, VIEW),
                       (predict(QUEUE_REAR, 0.0, 0.0, DEFAULT_LENGTH_M, 0.0),
                        SignalView.unavailable())):
        ahead = arr.expected_lead(lead, view, LIM)
        assert ahead.discharge_at is None
        assert arr.earliest_behind_lead(ahead, LIM, 0.0, 10.0)[0] == np.inf
    plan = arr.plan_arrival(START, VIEW, LIM, 0.0, lead=lost)
    assert plan.case == arr.HOLD and plan.t_p is None


def test_a_lead_far_ahead_changes_no_arrival():
    far = predict(150.0, 10.0, 0.0, DEFAULT_LENGTH_M, 0.0)
    with_lead = arr.plan_arrival(START, VIEW, LIM, 0.0, lead=far)
    without = arr.plan_arrival(START, VIEW, LIM, 0.0)
    assert with_lead.t_lead < with_lead.t_e
    assert (with_lead.case, with_lead.t_p, with_lead.v_p) == (without.case, without.t_p,
                                                               without.v_p)


@pytest.mark.parametrize('name', list(LEADS))
def test_both_planners_arrive_no_earlier_than_the_shared_earliest_arrival(
        planner, analytical, name):
    now, ego, lead = LEADS[name]
    view = view_of(name)
    t_lead, _ = arr.earliest_behind_lead(arr.expected_lead(lead, view, LIM), LIM, now,
                                         arr.plan_arrival(ego, view, LIM, now).v_e)
    for plugin in (analytical, planner):
        plugin.reset()
        plan = plugin.plan(ego, view, now, lead=lead)
        when = crossing_time(plan.t, plan.s, LIM.stop_line, plan.v)
        if when is not None:   # None: it stops behind the lead, inside the horizon
            assert when >= t_lead - 1e-4, plugin.name   # interpolated between samples
        if plan.meta.get('t_arrival') is not None:
            assert plan.meta['t_arrival'] >= t_lead - 1e-6, plugin.name


# ----------------------------------------------------------------- the optimization QP

@pytest.mark.parametrize('name', list(LEADS))
def test_the_qp_plan_keeps_the_following_rule(planner, name):
    now, ego, lead = LEADS[name]
    view = view_of(name)
    planner.reset()
    plan = planner.plan(ego, view, now, lead=lead)
    assert not plan.meta['fallback'], plan.meta['status']
    assert plan.meta['lead_relaxed_steps'] == 0        # the start keeps the rule
    ahead = arr.plan_arrival(ego, view, LIM, now, lead=lead).lead
    assert float(rule_excess(plan, ahead).max()) <= 2e-3
    inside = plan.t <= lead.end_time   # the prediction itself (beyond: the continuation)
    assert float(np.min(lead.positions(plan.t[inside]) - plan.s[inside])) >= D0 - 2e-3


def test_a_lead_that_binds_makes_the_rows_active(planner):
    """The queue: the plan waits behind it (the rows decide, not the stop line)."""
    now, ego, lead = LEADS['queue standing at the line']
    planner.reset()
    plan = planner.plan(ego, VIEW, now, lead=lead)
    ahead = arr.plan_arrival(ego, VIEW, LIM, now, lead=lead).lead
    assert float(rule_excess(plan, ahead).max()) > -0.01
    free = planner.plan(ego, VIEW, now)
    assert free.s[-1] > plan.s[-1] + 1.0   # alone it would be further by the horizon's end


def test_a_cut_in_inside_the_rule_still_gets_a_plan(planner):
    """The start breaks the rule (5 m ahead, 1 m/s slower): the relaxed rows keep the QP
    feasible, the plan brakes at once and keeps the rule wherever full braking could."""
    now, ego, lead = CUT_IN
    assert ego.s + H * ego.v > lead.s[0] - D0
    planner.reset()
    plan = planner.plan(ego, VIEW, now, lead=lead)
    assert not plan.meta['fallback'], plan.meta['status']
    assert plan.meta['lead_relaxed_steps'] > 0
    p = planner.problem
    n = len(plan.t)
    ahead = arr.plan_arrival(ego, VIEW, LIM, now, lead=lead).lead
    bound = p.lead_bounds(ahead.positions(now + LIM.dt * np.arange(p.steps + 1)), ego.s,
                          ego.v, ego.a)[:n]
    assert float(np.max(plan.s + H * plan.v - bound)) <= 2e-3
    rule = ahead.positions(plan.t) - D0
    kept = bound <= rule + 1e-9
    assert kept[-1] and float(np.max((plan.s + H * plan.v - rule)[kept])) <= 2e-3
    assert plan.a[1] < 0 and float(np.min(lead.positions(plan.t) - plan.s)) > 0


def test_an_arrival_the_lead_does_not_leave_room_for_falls_back_on_following(planner):
    """Green until 49.9 s; the ego could be at the line by 49.2 s alone, but the lead stops
    6 m past the line, so the ego has to slow down before it and cannot clear the line
    before the window closes (no solution with the arrival's targets: IPOPT finds the
    problem infeasible). The QP then follows: it stays behind the line, behind the lead."""
    now = 38.3512373726351
    ego = EgoState(67.28442927712989, 2.8859810060332984, 1.2272164959882863)
    lead = predict(ego.s + 67.75580967676268, 7.897455127091481, -1.0, DEFAULT_LENGTH_M, now)
    p = planner.problem
    plan = arr.plan_arrival(ego, GREEN, LIM, now, lead=lead, with_critical_time=False)
    lead_ub = p.lead_bounds(plan.lead.positions(now + LIM.dt * np.arange(p.steps + 1)), ego.s,
                            ego.v, ego.a)
    tg = targets_for(plan, ego, now, p, 100.0, 1.0, lead_ub)
    guess = planner._analytical(ego, GREEN, now, p.steps * LIM.dt, lead)
    warm = p.guess_from(guess.s, guess.v, guess.a)
    assert not IpoptBackend(p, tol=1e-6).solve(tg, warm, lead_ub).success
    planner.reset()
    out = planner.plan(ego, GREEN, now, lead=lead)
    assert not out.meta['fallback'], out.meta['status']
    assert out.meta['lead_targets'] == 'follow'
    assert float(out.s.max()) <= LIM.stop_line + 1e-6
    assert float(rule_excess(out, plan.lead).max()) <= 2e-3


def test_the_braking_trajectory_the_relaxation_rests_on():
    planner = load_planner('optimization', {})
    p = planner.problem
    dt = LIM.dt

    @settings(max_examples=150, deadline=None, derandomize=True, database=None)
    @given(v0=st.floats(0.0, LIM.v_max), a0=st.floats(LIM.a_min, LIM.a_max))
    def check(v0, a0):
        v0, a0 = arr.physical_start(v0, a0, LIM)
        # physical_start's cap is the continuous one; the discrete model loses |a| dt/2
        # more in a release, so from the last |a| dt/2 before the cap no discrete
        # trajectory stops with v >= 0 (the QP itself has no solution there)
        assume(v0 >= release_loss(np.array([a0]), LIM.j_max * dt, dt)[0])
        s, v = p.braking(3.0, v0, a0)
        a = np.diff(v) / dt
        assert s[0] == 3.0 and v[0] == v0
        assert np.all(v >= 0) and v[-1] == pytest.approx(0.0, abs=1e-9)
        assert np.all(a >= LIM.a_min - 1e-9)
        jerk = np.diff(np.concatenate(([a0], a))) / dt
        assert np.all(jerk >= LIM.j_min - 1e-6) and np.all(jerk <= LIM.j_max + 1e-6)
        # the QP's own dynamics: s+ = s + v dt + a dt²/2
        np.testing.assert_allclose(np.diff(s), v[:-1] * dt + a * dt * dt / 2, atol=1e-9)
    check()


def test_hpipm_rows_are_the_same_problem_as_ipopts(planner):
    """The stage-wise row order CasADi's hpipm interface wants (per stage the dynamics,
    then the general row; the last stage's row last), checked by solving: HPIPM and IPOPT
    (tight) agree on a problem whose rows are active."""
    u = load_planner('optimization', {'fine_steps': 360, 'coarse_steps': 1}).problem
    for k in (0, 7, u.N):   # today's uniform grid: one row per stage
        row = int(u.lead_rows[k])
        cols = u.A_lead[row, :].sparsity().get_col()
        assert cols == [int(u.i_s[k]), int(u.i_v[k])]
        assert float(u.A_lead[row, u.i_v[k]]) == H
    assert list(u.lead_rows[:2]) == [NX, 2 * NX + 1] and u.lead_rows[-1] == u.na - 1
    p = planner.problem     # the default grid: a row per dt step, after each stage's dynamics
    assert len(p.lead_rows) == int(np.sum(p.row_slots))
    assert sorted(p.row_step[p.row_step >= 0].tolist()) == list(range(p.steps + 1))
    now, ego, lead = LEADS['queue standing at the line']
    plan = arr.plan_arrival(ego, VIEW, LIM, now, lead=lead, with_critical_time=False)
    lead_ub = p.lead_bounds(plan.lead.positions(now + LIM.dt * np.arange(p.steps + 1)), ego.s,
                            ego.v, ego.a)
    tg = targets_for(plan, ego, now, p, 100.0, 1.0, lead_ub)
    guess = planner._analytical(ego, VIEW, now, p.steps * LIM.dt, lead)
    warm = p.guess_from(guess.s, guess.v, guess.a)
    qp = planner.backend.solve(tg, warm, lead_ub)
    ref = IpoptBackend(p, tol=1e-8).solve(tg, warm, lead_ub)
    assert qp.success, qp.status
    assert ref.success, ref.status
    s_dt, v_dt, _ = p.on_dt_grid(qp.raw)
    active = s_dt + H * v_dt > lead_ub - 1e-2
    assert active.sum() > 10
    f_qp, f_ref = p.fuel_of(qp.raw), p.fuel_of(ref.raw)
    assert abs(f_qp - f_ref) / f_ref <= 0.005
    assert np.max(np.abs(qp.s - ref.s)) < 0.5


def test_without_a_lead_the_qp_is_todays(planner):
    """No lead, no rows: the solve is the one of the problem without them, bit for bit
    (a conic solver built here with API 2's options and dynamics-only matrix), and
    plan(..., lead=None) is plan(...)."""
    p = planner.problem
    st_ = p.settings
    n = p.N
    today = ca.conic('today', 'hpipm', {'h': p.H_sparsity, 'a': p.A.sparsity()},
                     {'error_on_fail': False, 'N': n, 'nx': [NX] * (n + 1),
                      'nu': [NU] * n + [0], 'ng': [0] * (n + 1),
                      'hpipm': {'mode': 'speed_abs', 'iter_max': st_.iter_max,
                                'res_g_max': st_.tol, 'res_b_max': st_.tol,
                                'res_d_max': st_.tol, 'res_m_max': st_.tol,
                                'warm_start': 1}})
    assert p.A.size1() == n * NX
    for now, ego in ((0.0, START), (12.0, EgoState(55.0, 4.0, 0.2)), (25.0, EgoState(110.0, 6.5, 0.5))):
        plan = arr.plan_arrival(ego, VIEW, LIM, now, with_critical_time=False)
        tg = targets_for(plan, ego, now, p, 100.0, 1.0)
        guess = planner._analytical(ego, VIEW, now, n * LIM.dt)
        warm = p.guess_from(guess.s, guess.v, guess.a)
        sol = planner.backend.solve(tg, warm)
        H_, g, lbx, ubx, x0 = planner.backend._inputs(_target_vector(tg, planner.problem), ca.DM(warm))
        ref = today(h=H_, g=g, a=p.A, lbx=lbx, ubx=ubx, lba=0.0, uba=0.0, x0=x0)
        assert np.array_equal(sol.raw, np.asarray(ref['x']).ravel())
    for plugin in (planner, load_planner('analytical', {})):
        for now, ego in ((0.0, START), (30.0, EgoState(150.0, 3.0, -0.5))):
            plugin.reset()
            a = plugin.plan(ego, VIEW, now)
            plugin.reset()
            b = plugin.plan(ego, VIEW, now, lead=None)
            for x, y in zip((a.t, a.s, a.v, a.a), (b.t, b.s, b.v, b.a), strict=True):
                assert np.array_equal(x, y)


# ----------------------------------------------------------------- the analytical cap

def test_the_analytical_plan_stops_behind_a_lead_stopping_short_of_the_line(analytical):
    now, ego, lead = LEADS['lead braking at 4 m/s² to a stop']
    plan = analytical.plan(ego, VIEW, now, lead=lead)
    assert plan.meta['lead_cap'] == 'stop_behind' and not plan.meta['fallback']
    ahead = arr.plan_arrival(ego, VIEW, LIM, now, lead=lead).lead
    assert float(rule_excess(plan, ahead).max()) <= 0.05
    assert plan.v[-1] == 0.0 and plan.s[-1] < float(lead.s[-1]) - D0 + 1e-6


@pytest.mark.parametrize('name', list(LEADS))
def test_the_analytical_plan_keeps_the_rule_before_the_line(analytical, name):
    now, ego, lead = LEADS[name]
    view = view_of(name)
    plan = analytical.plan(ego, view, now, lead=lead)
    ahead = arr.plan_arrival(ego, view, LIM, now, lead=lead).lead
    before = plan.s <= LIM.stop_line
    assert float(rule_excess(plan, ahead)[before].max()) <= 0.05
    # and past it, inside the lead's prediction, it never comes within d0 of the lead
    inside = plan.t <= lead.end_time
    assert float(np.min(lead.positions(plan.t[inside]) - plan.s[inside])) >= D0 - 0.05


def test_a_cut_in_makes_the_analytical_plan_brake_no_later_than_full_braking(analytical):
    now, ego, lead = CUT_IN
    plan = analytical.plan(ego, VIEW, now, lead=lead)
    assert not plan.meta['fallback']
    assert plan.meta.get('lead_cap') == 'stop_behind'
    assert float(np.min(lead.positions(plan.t) - plan.s)) > 0


def test_lead_prediction_types_are_the_shared_ones():
    lead = predict(30.0, 4.0, 0.0, DEFAULT_LENGTH_M, 0.0)
    assert isinstance(lead, LeadPrediction)
    ahead = arr.expected_lead(lead, VIEW, LIM)
    times = np.array([0.0, 5.0, 9.9, 20.0])
    np.testing.assert_allclose(ahead.positions(times), lead.positions(times))
