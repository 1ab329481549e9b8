"""Optimization planner: the fuel-optimal arrival as a convex QP, built once, warm-started.

Per call: the shared arrival logic picks t_p and v_p; they become bounds of the fixed-size
problem (ocp.py); the solver is called with the previous solution shifted as warm start.
A failed solve, a constraint-violating result or a solve slower than `deadline_ms` gives
the analytical plan instead, flagged as a fallback with the reason in `status`.
"""
from __future__ import annotations

import time

import numpy as np
from eco_common.crossing import crossing_time, reached
from eco_common.fuel import FuelModel
from eco_common.params import ParamSpec
from eco_common.trajectory import EgoState, Trajectory

from eco_planner_pkg import arrival as arr
from eco_planner_pkg.composite import cut_at_exit
from eco_planner_pkg.ocp import (
    ArrivalProblem,
    IpoptBackend,
    OcpSettings,
    OcpTargets,
    arrival_step,
    qp_backend,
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

NAME = 'optimization'
SOLVERS = ('hpipm', 'osqp', 'ipopt')


def targets_for(plan: arr.ArrivalPlan, ego: EgoState, now: float, problem: ArrivalProblem,
                speed_tolerance: float, free_arrival_margin: float) -> OcpTargets:
    """Translate the arrival decision into bounds of the fixed-size problem.

    When t_p is within free_arrival_margin of t_e (cruise, or nearly), a terminal condition
    at t_p would sit on the edge of the feasible set, where any difference between the
    continuous-time t_e and the discrete model makes it infeasible. The arrival is then left
    free: the vehicle may not pass the line before the window opens, and tracks v_exp.
    """
    dt, n = problem.limits.dt, problem.N
    v0, a0 = arr.physical_start(ego.v, ego.a, problem.limits)
    if plan.case == arr.PASSED:
        return OcpTargets(ego.s, v0, a0, None, 0.0, 0.0, 0)
    if plan.case == arr.HOLD or plan.t_p is None or arrival_step(plan.t_p, now, dt) > n:
        # no crossing inside the horizon: be stopped at the line at its end
        return OcpTargets(ego.s, v0, a0, n, 0.0, 0.0, n + 1)
    k_arrival = max(arrival_step(plan.t_p, now, dt), 1)
    # by the last step inside the window the vehicle must be past the line
    k_close = int((plan.window.end - now) / dt) - 1
    if plan.case == arr.STOP_THEN_PROCEED:
        k_depart = min(max(arrival_step(plan.t_depart, now, dt), k_arrival), n + 1)
        if k_depart >= k_close:   # the window closes before the dwell is over: hold
            return OcpTargets(ego.s, v0, a0, k_arrival, 0.0, 0.0, n + 1)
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


class OptimizationPlanner(PlannerPlugin):
    name = NAME
    parameters = (  # read-only: configure() reads them once, to build the solver
        # 360 steps of dt = 36 s: the reference arrival from t0 (34.8 s + green_start_margin) fits
        ParamSpec('horizon_steps', 360, 'fixed horizon N (steps of dt); the solver is built '
                  'once for it', 20, 2000, read_only=True),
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
        if self.fuel.eta - self.fuel.theta * self.limits.dt / 2 <= 0 or self.fuel.gamma <= 0:
            raise ValueError('fuel coefficients make the problem non-convex along the dynamics '
                             '(need gamma > 0 and eta > theta dt / 2)')
        solver = str(p['qp_solver'])
        self.settings = OcpSettings(int(p['horizon_steps']), float(p['w_speed']),
                                    float(p['w_jerk']), float(p['cost_scale']),
                                    solver if solver != 'ipopt' else 'hpipm',
                                    float(p['tol']), int(p['iter_max']), float(p['mu0']),
                                    float(p['w_arrival_speed']))
        self.problem = ArrivalProblem(self.limits, self.fuel, self.settings)
        if solver == 'ipopt':
            self.backend = IpoptBackend(self.problem, tol=float(p['tol']),
                                        max_iter=int(p['iter_max']))
        else:
            self.backend = qp_backend(self.problem)
        self.reset()

    def reset(self):
        self._previous: tuple | None = None

    def _warm_start(self, now: float, targets: OcpTargets):
        """The previous solution shifted to `now`, or None when it does not fit any more.

        After a change of the arrival (a red extension, a new case) the shifted previous
        plan is far from the new optimum and an interior-point method does better from the
        analytical plan for the new targets.
        """
        if self._previous is None:
            return None
        prev_now, prev_x, prev_dm, prev_targets = self._previous
        steps = int(round((now - prev_now) / self.limits.dt))
        n = self.problem.N
        if _arrival_key(prev_targets, steps, n) != _arrival_key(targets, 0, n):
            return None
        if steps == 1 and prev_dm is not None and hasattr(self.backend, 'shift_one'):
            return self.backend.shift_one(prev_dm)
        if 0 <= steps < self.problem.N:
            return self.problem.shift(prev_x, steps)
        return None

    def plan(self, ego, signal, now):
        started = time.perf_counter()
        lim = self.limits
        horizon = self.problem.N * lim.dt
        plan = arr.plan_arrival(ego, signal, lim, now, float(self.params['window_margin']),
                                with_critical_time=False)
        targets = targets_for(plan, ego, now, self.problem,
                              float(self.params['arrival_speed_tolerance']),
                              float(self.params['free_arrival_margin']))
        warm = self._warm_start(now, targets)
        warm_kind = 'shifted'
        if warm is None:
            warm_kind = 'analytical'
            # an interior-point warm start needs a sensible primal point: the analytical plan
            guess = self._analytical(ego, signal, now, horizon)
            warm = self.problem.guess_from(guess.s, guess.v, guess.a)
        sol = self.backend.solve(targets, warm)
        total_ms = (time.perf_counter() - started) * 1e3
        reason = None
        if not sol.success:
            reason = f'solver_failed({sol.status})'
        elif total_ms > float(self.params['deadline_ms']):
            reason = f'deadline({total_ms:.1f}ms)'
        if reason is not None:
            self._previous = None
            fb = self._analytical(ego, signal, now, horizon)
            meta = dict(fb.meta)
            meta.update({META_FALLBACK: True, META_STATUS: f'fallback:{reason}',
                         'solve_ms': total_ms, 'iterations': sol.iterations,
                         'fallback_case': fb.meta.get(META_CASE)})
            return Trajectory(fb.t, fb.s, fb.v, fb.a, now, self.name, meta)
        self._previous = (now, sol.raw, sol.dm, targets)
        t_grid = now + lim.dt * np.arange(self.problem.N + 1)
        s, v, a = sol.s.copy(), np.maximum(sol.v, 0.0), sol.a.copy()
        # the interior-point solution meets the fixed initial state only to its tolerance
        s[0], v[0], a[0] = targets.s0, *arr.physical_start(ego.v, ego.a, lim)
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
                'fuel': self.problem.fuel_of(sol.raw)}
        traj = Trajectory.from_arrays(t_grid, s, v, a, now, self.name, **meta)
        return cut_at_exit(traj, lim)

    def _analytical(self, ego, signal, now, horizon) -> Trajectory:
        return analytical_plan(ego, signal, now, self.limits, horizon, self.name,
                               float(self.params['window_margin']))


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


def _crossing(t, s, v, stop_line) -> tuple[float | None, float | None]:
    """When and how fast the plan passes the stop line (None when it does not, or when it
    starts beyond it); a planned arrival that waits on the line passes when it leaves."""
    when = None if not reached(stop_line, s[0]) else crossing_time(t, s, stop_line, v)
    if when is None:
        return None, None
    return when, float(np.interp(when, t, v))
