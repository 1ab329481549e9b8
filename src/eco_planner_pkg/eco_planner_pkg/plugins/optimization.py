"""Optimization planner: the fuel-optimal arrival as a convex QP, built once, warm-started.

Per call: the shared arrival logic picks t_p and v_p; they become bounds of the fixed-size
problem (ocp.py); the solver is called with the previous solution shifted as warm start.
A failed solve, a constraint-violating result or a solve slower than `deadline_ms` gives
the analytical plan instead, flagged as a fallback with the reason in `status`.

With a vehicle ahead (API 3) the arrival is no earlier than the shared earliest arrival
behind it (arrival.earliest_behind_lead), and every stage keeps the car-following rule
s_k + h v_k <= s_lead(t_k) - d0, relaxed to full braking where the start cannot keep it
(ocp.py); the lead is the one arrival.expected_lead continues (a queue discharges).
"""
from __future__ import annotations

import time

import numpy as np
from eco_common.crossing import crossing_time, reached
from eco_common.fuel import FuelModel
from eco_common.lead import FOLLOW_MIN_GAP_M, FOLLOW_TIME_GAP_S
from eco_common.params import ParamSpec
from eco_common.trajectory import EgoState, Trajectory

from eco_planner_pkg import arrival as arr
from eco_planner_pkg.composite import exit_length
from eco_planner_pkg.ocp import (
    LEAD_SLACK_M,
    ArrivalProblem,
    IpoptBackend,
    OcpSettings,
    OcpTargets,
    QpBackend,
    arrival_problems,
    arrival_step,
    qp_backend,
    start_state,
)
from eco_planner_pkg.plugin_api import (
    META_CASE,
    META_FALLBACK,
    META_STATUS,
    META_T_ARRIVAL,
    META_V_ARRIVAL,
    PlannerPlugin,
)
from eco_planner_pkg.plugins.analytical import analytical_plan
from eco_planner_pkg.profiles import Kinematic, Profile, stop_segments

NAME = 'optimization'
SOLVERS = ('hpipm', 'osqp', 'ipopt')


def targets_for(plan: arr.ArrivalPlan, ego: EgoState, now: float, problem: ArrivalProblem,
                speed_tolerance: float, free_arrival_margin: float,
                lead_ub: np.ndarray | None = None) -> OcpTargets:
    """Translate the arrival decision into bounds of the fixed-size problem.

    When t_p is within free_arrival_margin of t_e (cruise, or nearly), a terminal condition
    at t_p would sit on the edge of the feasible set, where any difference between the
    continuous-time t_e and the discrete model makes it infeasible. The arrival is then left
    free: the vehicle may not pass the line before the window opens, and tracks v_exp.

    `lead_ub` (ArrivalProblem.lead_bounds): a stop at the line that the following rule
    does not leave room for (a lead standing before it, or still short of it at the
    horizon's end) becomes a stop behind the lead: short of the lowest bound of the last
    HOLD_SETTLE_S (a lead that has only just started to move) by _moving_margin.
    """
    dt, n = problem.limits.dt, problem.steps
    line = problem.limits.stop_line
    v0, a0 = arr.physical_start(ego.v, ego.a, problem.limits)

    def stop_at(k: int) -> float | None:
        if lead_ub is None or plan.lead is None:
            return None
        settle = max(k - int(round(HOLD_SETTLE_S / dt)), 0)
        x = (float(np.min(lead_ub[settle:k + 1])) - LEAD_SLACK_M
             - _moving_margin(plan.lead, now + k * dt, problem.limits))
        if x >= line:
            return None
        # never short of where full braking stops (no plan could stop before it)
        s_b, _ = problem.braking(ego.s, v0, a0)
        return max(x, float(s_b[k]) + LEAD_SLACK_M / 2)

    if plan.case == arr.PASSED:
        return OcpTargets(ego.s, v0, a0, None, 0.0, 0.0, 0)
    if plan.case == arr.HOLD or plan.t_p is None or arrival_step(plan.t_p, now, dt) > n:
        # no crossing inside the horizon: be stopped at the line at its end
        return OcpTargets(ego.s, v0, a0, n, 0.0, 0.0, n + 1, s_arrival=stop_at(n))
    k_arrival = max(arrival_step(plan.t_p, now, dt), 1)
    # by the last step inside the window the vehicle must be past the line
    k_close = int((plan.window.end - now) / dt) - 1
    if plan.case == arr.STOP_THEN_PROCEED:
        k_depart = min(max(arrival_step(plan.t_depart, now, dt), k_arrival), n + 1)
        if k_depart >= k_close:   # the window closes before the dwell is over: hold
            return OcpTargets(ego.s, v0, a0, k_arrival, 0.0, 0.0, n + 1,
                              s_arrival=stop_at(k_arrival))
        return OcpTargets(ego.s, v0, a0, k_arrival, 0.0, 0.0, k_depart,
                          k_clear=k_close if k_close <= n else None)
    if plan.t_p - plan.t_e <= free_arrival_margin:
        # s <= stop line up to the first step at or after the green start, so that even
        # the crossing interpolated between two samples is not before it
        k_green = min(max(arrival_step(plan.window.start, now, dt) + 1, 0), n + 1)
        return OcpTargets(ego.s, v0, a0, None, 0.0, 0.0, k_green, k_track=0,
                          k_clear=k_close if k_close <= n else None)
    v_hi = plan.v_p
    k_clear = max(k_close, k_arrival + 1)
    return OcpTargets(ego.s, v0, a0, k_arrival, max(v_hi - speed_tolerance, 0.0), v_hi,
                      k_arrival, k_clear=k_clear if k_clear <= n else None)


def follow_targets(plan: arr.ArrivalPlan, ego: EgoState, now: float,
                   problem: ArrivalProblem) -> OcpTargets:
    """The targets a QP behind a lead falls back on when those of targets_for have no
    solution (an arrival the lead allows but the ego cannot make from where it is: the
    estimate judges the lead alone; a window that closes before the ego, held back by
    the lead, can clear the line): no arrival condition, v_exp tracked from the start, the
    following rows hold the ego back, and the stop line holds until the green starts if
    the window stays open past the horizon, else throughout (a crossing that might come
    after the window closes cannot be excluded by a convex constraint, so none is
    planned; the next call tries the arrival again). Feasible whenever full braking stops
    before the line (which the relaxed rows allow), or the ego has passed it.
    """
    dt, n = problem.limits.dt, problem.steps
    v0, a0 = arr.physical_start(ego.v, ego.a, problem.limits)
    if plan.case == arr.PASSED:
        return OcpTargets(ego.s, v0, a0, None, 0.0, 0.0, 0, k_track=0)
    k_depart = n + 1
    window = plan.window
    if (window is not None and not window.must_stop
            and int((window.end - now) / dt) - 1 > n):
        k_depart = min(max(arrival_step(window.start, now, dt) + 1, 0), n + 1)
    return OcpTargets(ego.s, v0, a0, None, 0.0, 0.0, k_depart, k_track=0)


def _moving_margin(lead: arr.ExpectedLead, when: float, limits) -> float:
    """How far short of the following bound at `when` a stop at `when` must be planned.

    Standing (a stop behind a stopped lead): 0. Behind a lead still moving at v then, a
    stop right at its bound cannot be reached (the ego would have to be closer than the
    rule just before); the stop is planned where one that follows at v on the bound and
    then brakes (jerk-limited, |a_min|/2) comes to rest: v (T_stop + h) - D_stop short.
    LEAD_SLACK_M more keeps the terminal state off the row (on it, the row would be
    active at every feasible point, what an interior-point method cannot solve).
    """
    v = float(lead.states([when])[1][0])
    if v < arr.QUEUE_STANDING_SPEED:
        return 0.0
    stop = Profile(0.0, Kinematic(0.0, v, 0.0),
                   stop_segments(v, 0.0, -limits.a_min / 2, limits.jerk))
    return max(v * (stop.end_time + FOLLOW_TIME_GAP_S) - stop.end_state.s, 0.0)


class OptimizationPlanner(PlannerPlugin):
    api_version = 3   # plan() takes the lead
    name = NAME
    parameters = (  # read-only: configure() reads them once, to build the solver
        # 360 steps of dt = 36 s: the reference arrival from t0 (34.8 s + green_start_margin) fits
        ParamSpec('horizon_steps', 360, 'fixed horizon N (steps of dt); the solver is built '
                  'once for it', 20, 2000, read_only=True),
        # the time grid (ocp.grid_steps; docs/packages/eco_planner_pkg.md, "The time grid"):
        # 10 steps of dt, then 0.5 s stages; fine_steps 360 / coarse_steps 1 is today's grid
        ParamSpec('fine_steps', 10, 'the first stages of the horizon are steps of dt, this '
                  'many of them (the plan that is executed); horizon_steps or more: a uniform '
                  'grid', 1, 2000, read_only=True),
        ParamSpec('coarse_steps', 5, 'after the fine ones, the stages are this many steps of '
                  'dt long, one of them shortened so that a node is on the arrival (1: a '
                  'uniform grid)', 1, 10, read_only=True),
        ParamSpec('qp_solver', 'hpipm', 'solver: hpipm (structure-exploiting IPM, default), '
                  'osqp, or ipopt (built-once NLP, for comparison)', read_only=True,
                  choices=SOLVERS),
        ParamSpec('tol', 3e-4, 'residual tolerance of the QP solver', 1e-10, 1e-2,
                  read_only=True),
        ParamSpec('iter_max', 50, 'iteration cap of the solver (bounds the solve time)', 5, 5000,
                  read_only=True),
        ParamSpec('mu0', 0.0, 'HPIPM initial barrier parameter (0: HPIPM default)', 0.0, 1e6,
                  read_only=True),
        ParamSpec('deadline_ms', 25.0, 'a solve slower than this is discarded for the '
                  'analytical plan (flagged fallback)', 0.1, 10000.0, read_only=True),
        ParamSpec('free_arrival_margin', 1.0, 'when t_p - t_e is below this (s) the '
                  'arrival time is left free (no terminal condition at the edge of '
                  'feasibility)', 0.0, 30.0, read_only=True),
        ParamSpec('w_speed', 0.05, 'weight of (v - v_exp)² after the departure step, '
                  'per (m/s)² s', 0.0, 100.0, read_only=True),
        ParamSpec('w_jerk', 1e-6, 'weight of j², per (m/s³)²', 0.0, 1.0, read_only=True),
        ParamSpec('cost_scale', 1e4, 'objective scaling for the solver', 1.0, 1e8,
                  read_only=True),
        ParamSpec('arrival_speed_tolerance', 100.0, 'the arrival speed may be this much '
                  'below v_p (m/s) when v_p is not reachable; 0 is the hard terminal '
                  'condition of METHOD.md (infeasible QP -> fallback)', 0.0, 100.0,
                  read_only=True),
        ParamSpec('w_arrival_speed', 0.1, 'reward per m/s of arrival speed (keeps it at '
                  'v_p when reachable)', 0.0, 1e3, read_only=True),
        ParamSpec('window_margin', 0.0, 'an arrival must leave this much green before the '
                  'window ends (s)', 0.0, 30.0, read_only=True),
        ParamSpec('alpha', FuelModel.alpha, 'fuel model α', 0.0, 10.0, read_only=True),
        ParamSpec('beta', FuelModel.beta, 'fuel model β', 0.0, 10.0, read_only=True),
        ParamSpec('gamma', FuelModel.gamma, 'fuel model γ', 0.0, 10.0, read_only=True),
        ParamSpec('theta', FuelModel.theta, 'fuel model θ', -10.0, 10.0, read_only=True),
        ParamSpec('eta', FuelModel.eta, 'fuel model η', 0.0, 10.0, read_only=True),
    )

    def configure(self, params):
        self._apply_params(params)
        p = self.params
        self.fuel = FuelModel(*(float(p[k]) for k in ('alpha', 'beta', 'gamma', 'theta', 'eta')))
        # on every grid: the objective is the dt grid's sum (ArrivalProblem._coarse_objective),
        # convex under the same condition
        if self.fuel.eta - self.fuel.theta * self.limits.dt / 2 <= 0 or self.fuel.gamma <= 0:
            raise ValueError('fuel coefficients make the problem non-convex along the dynamics '
                             '(need gamma > 0 and eta > theta dt / 2)')
        solver = str(p['qp_solver'])
        self.settings = OcpSettings(int(p['horizon_steps']), float(p['w_speed']),
                                    float(p['w_jerk']), float(p['cost_scale']),
                                    solver if solver != 'ipopt' else 'hpipm',
                                    float(p['tol']), int(p['iter_max']), float(p['mu0']),
                                    float(p['w_arrival_speed']), int(p['fine_steps']),
                                    int(p['coarse_steps']))
        # one problem per grid phase (ocp.grid_steps; a uniform grid has one), all built
        # here: a phase built on its first use would cost a replan its deadline
        self.problems = arrival_problems(self.limits, self.fuel, self.settings)
        self.problem = self.problems[self.settings.coarse_steps if len(self.problems) > 1
                                     else 1]
        if solver == 'ipopt':
            self.backends = {k: IpoptBackend(pr, tol=float(p['tol']), max_iter=int(p['iter_max']))
                             for k, pr in self.problems.items()}
        else:
            self.backends = {k: qp_backend(pr) for k, pr in self.problems.items()}
        self.backend = self.backends[self.problem.phase]
        self.reset()

    def reset(self):
        self._previous: tuple | None = None
        self._rows_close = False   # the last plan behind a lead came close to the rule

    def _warm_start(self, now: float, targets: OcpTargets, with_lead: bool,
                    problem: ArrivalProblem):
        """The previous solution shifted to `now`, or None when it does not fit any more.

        After a change of the arrival (a red extension, a new case) the shifted previous
        plan is far from the new optimum and an interior-point method does better from the
        analytical plan for the new targets.
        """
        if self._previous is None:
            return None
        prev_now, prev_x, prev_dm, prev_targets, prev_lead, prev_problem = self._previous
        steps = int(round((now - prev_now) / self.limits.dt))
        n = problem.steps
        if prev_lead != with_lead:   # a lead appeared or went: start from the new plan
            return None
        before, now_key = _arrival_key(prev_targets, steps, n), _arrival_key(targets, 0, n)
        if before != now_key and not (with_lead and _drifted(before, now_key)):
            return None
        backend = self.backends[problem.phase]
        if steps == 1 and prev_dm is not None and isinstance(backend, QpBackend):
            if problem.uniform:
                return backend.shift_one(prev_dm)
            shifted = problem.shifted_dm(prev_dm, prev_problem)   # no conversion of the DM
            if shifted is not None:
                return shifted
        if 0 <= steps < n:
            return problem.shift(prev_x, steps, prev_problem)
        return None

    def plan(self, ego, signal, now, lead=None):
        started = time.perf_counter()
        lim = self.limits
        problem = self.problem
        horizon = problem.steps * lim.dt
        plan = arr.plan_arrival(ego, signal, lim, now, float(self.params['window_margin']),
                                with_critical_time=False, lead=lead)
        t_grid = now + lim.dt * np.arange(problem.steps + 1)   # the plan's (contract.py)
        lead_ub = None
        speed_tolerance = float(self.params['arrival_speed_tolerance'])
        free_margin = float(self.params['free_arrival_margin'])
        targets = targets_for(plan, ego, now, problem, speed_tolerance, free_margin)
        problem = self.problems[problem.phase_for(targets, now)]
        backend = self.backends[problem.phase]
        if plan.lead is not None:
            lead_s = plan.lead.positions(t_grid)   # the rule's rows judge every step
            lead_ub = problem.lead_bounds(lead_s, ego.s, *arr.physical_start(ego.v, ego.a, lim))
            # the stop behind the lead (targets_for's stop_at) reads the bounds
            targets = targets_for(plan, ego, now, problem, speed_tolerance, free_margin,
                                  lead_ub)
        warm = self._warm_start(now, targets, lead_ub is not None, problem)
        warm_kind = 'shifted'
        if warm is None:
            warm_kind = 'analytical'
            # an interior-point warm start needs a sensible primal point: the analytical plan
            guess = self._analytical(ego, signal, now, horizon, lead)
            warm = problem.guess_from(guess.s, guess.v, guess.a)
        relaxed = 0
        if lead_ub is not None:
            # stages where full braking could not keep the rule (the bound is relaxed)
            relaxed = int(np.count_nonzero(lead_ub > lead_s - FOLLOW_MIN_GAP_M + 1e-9))
        lead_targets = 'arrival'
        if lead_ub is None:
            sol = backend.solve(targets, warm)
        else:
            sol = self._solve_behind(backend, targets, warm, lead_ub, relaxed, warm_kind)
            if not sol.success:
                # the arrival the lead allows is one the ego cannot make: follow instead
                follow = follow_targets(plan, ego, now, problem)
                again = self._solve_behind(backend, follow, warm, lead_ub, relaxed, warm_kind,
                                           retry=True)
                again.status = f'{sol.status}=>follow:{again.status}'
                again.iterations += sol.iterations
                sol, targets, lead_targets = again, follow, 'follow'
        total_ms = (time.perf_counter() - started) * 1e3
        reason = None
        if not sol.success:
            reason = f'solver_failed({sol.status})'
        elif total_ms > float(self.params['deadline_ms']):
            reason = f'deadline({total_ms:.1f}ms)'
        if reason is not None:
            self._previous = None
            fb = self._analytical(ego, signal, now, horizon, lead)
            meta = dict(fb.meta)
            meta.update({META_FALLBACK: True, META_STATUS: f'fallback:{reason}',
                         'solve_ms': total_ms, 'iterations': sol.iterations,
                         'fallback_case': fb.meta.get(META_CASE)})
            return Trajectory(fb.t, fb.s, fb.v, fb.a, now, self.name, meta)
        self._previous = (now, sol.raw, sol.dm, targets, lead_ub is not None, problem)
        s, v, a = problem.on_dt_grid(sol.raw)
        fuel = problem.planned_fuel(v, a)   # on the dt grid (a uniform one's: fuel_of)
        np.maximum(v, 0.0, out=v)
        # the interior-point solution meets the fixed initial state only to its tolerance
        s[0], v[0], a[0] = targets.s0, *start_state(ego.v, ego.a, lim)
        # v >= 0 holds only to the solver's tolerance: a vehicle waiting at standstill would
        # otherwise be planned micrometres backwards
        np.maximum.accumulate(s, out=s)
        # ... and the stop-line bounds to ~tol: a stop planned at the line stays on it
        k_hold = targets.k_depart + (targets.k_arrival == targets.k_depart)
        k_hold = min(max(k_hold, 0), len(s))
        if k_hold and ego.s <= lim.stop_line:
            np.minimum(s[:k_hold], lim.stop_line, out=s[:k_hold])
        t_arrival, v_arrival = _crossing(t_grid, s, v, lim.stop_line)
        meta = {META_CASE: plan.case, 'warm_start': warm_kind,
                META_T_ARRIVAL: t_arrival,
                META_V_ARRIVAL: v_arrival,
                META_FALLBACK: False, META_STATUS: 'ok', 'solver': str(self.params['qp_solver']),
                'solver_status': sol.status, 'solve_ms': total_ms, 'qp_ms': sol.solve_ms,
                'iterations': sol.iterations, 't_e': plan.t_e, 't_p': plan.t_p,
                't_c': plan.t_c, 'v_p': plan.v_p,
                'fuel': fuel}
        if lead_ub is not None:
            meta.update(t_lead=plan.t_lead, lead_relaxed_steps=relaxed,
                        lead_targets=lead_targets,
                        lead_rows=getattr(sol, 'rows', 'active'))
        n = exit_length(s, lim)   # cut_at_exit's cut, before the one Trajectory is built
        return Trajectory.from_arrays(t_grid[:n], s[:n], v[:n], a[:n], now, self.name, **meta)

    def _solve_behind(self, backend, targets, warm, lead_ub, relaxed: int, warm_kind: str,
                      retry: bool | None = None):
        """One QP solve with the following rows (QpBackend: the solver choices below)."""
        if not isinstance(backend, QpBackend):
            return backend.solve(targets, warm, lead_ub)
        # the rows first when the start breaks the rule or the last plan ran close to them;
        # else first without them (their solution, if it keeps them, is exact). The robust
        # mode as the retry only where the fast one is known to stall (a start inside the
        # rule): elsewhere a failure is an infeasible arrival, which the follow targets fix
        sol = backend.solve(targets, warm, lead_ub,
                                 robust_first=bool(relaxed) and warm_kind == 'analytical',
                                 rows_first=bool(relaxed) or self._rows_close,
                                 retry=bool(relaxed) if retry is None else retry)
        self._rows_close = (sol.rows == 'active'
                            and -backend.p.rule_excess(sol.raw, lead_ub) < LEAD_ROWS_CLOSE_M)
        return sol

    def _analytical(self, ego, signal, now, horizon, lead=None) -> Trajectory:
        return analytical_plan(ego, signal, now, self.limits, horizon, self.name,
                               float(self.params['window_margin']), lead)


def _arrival_key(t: OcpTargets, shift: int, n: int) -> tuple:
    """The arrival-related targets, in the step numbering of a call `shift` steps later.

    Two calls with equal keys solve "the same" problem one step apart, so the shifted
    previous solution is a good warm start.
    """
    if t.k_depart > n:          # hold at the line at the horizon's end: moves with it
        return ('hold',)
    if t.k_depart <= 0:         # past the line (or green already): nothing to move
        return ('free', t.k_track is not None)

    def moved(k):
        return None if k is None else max(k - shift, 0)
    return (moved(t.k_arrival), t.k_arrival is None and moved(t.k_depart),
            t.k_track is not None)


# A stop behind a lead is planned short of the lowest following bound of this long before
# it (s): a lead that starts to move just before the horizon's end leaves no room to
# creep after it (an infeasible problem, measured on random states).
HOLD_SETTLE_S = 2.0
# Behind a lead the arrival drifts: a lead standing at the red line is predicted (constant
# acceleration) to stand for its whole prediction, so each replan puts the discharge, and
# the arrival, one step later until it moves. A shifted solution stays the better warm
# start for an arrival this many steps from the previous one (measured on the benchmark's
# queue: 103 of 471 calls started cold without it).
LEAD_DRIFT_STEPS = 3
# A plan whose following rows all have this much slack (m) was not held by them: the next
# call tries the QP without them first (QpBackend.solve's rows_first). Measured on the
# reference experiment behind a lead 50 m ahead at 8 m/s (it never binds): median replan
# 1.60 ms so, 1.78 ms solving with the rows every call, 1.28 ms with no lead at all.
LEAD_ROWS_CLOSE_M = 0.5


def _drifted(before: tuple, after: tuple) -> bool:
    """Two arrival keys that differ only by a drift of the arrival step of at most
    LEAD_DRIFT_STEPS."""
    if len(before) != 3 or len(after) != 3 or before[1:] != after[1:]:
        return False
    k0, k1 = before[0], after[0]
    return k0 is not None and k1 is not None and abs(k0 - k1) <= LEAD_DRIFT_STEPS


def _crossing(t, s, v, stop_line) -> tuple[float | None, float | None]:
    """When and how fast the plan passes the stop line (None when it does not, or when it
    starts beyond it); a planned arrival that waits on the line passes when it leaves."""
    when = None if not reached(stop_line, s[0]) else crossing_time(t, s, stop_line, v)
    if when is None:
        return None, None
    return when, float(np.interp(when, t, v))
