"""The arrival optimal-control problem of METHOD.md on a fixed grid, built once.

Variables per stage k = 0..N: state (s, v, a), and jerk j for k < N, ordered
[x0 j0 x1 j1 ... xN] (the stage-wise layout HPIPM's Riccati recursion exploits).
Dynamics: s+ = s + v dt + a dt²/2, v+ = v + a dt, a+ = a + j dt.

Objective: fuel dt Σ e(v_k, a_k) with e = α + βv + γv² + θva + ηa², plus, after the
vehicle may leave the stop line, w_speed dt Σ (v_k - v_exp)² (with a fuel-only objective
and a fixed horizon the optimum after the crossing would be to stop), plus w_jerk Σ j²,
minus w_arrival_speed · v(k_arrival). The terminal speed is bounded to [v_lo, v_p]; the
linear reward puts it on v_p whenever v_p is reachable, and on the highest reachable speed
when it is not, where an equality would make the whole QP infeasible.

Convexity: e is indefinite in (v, a) (γη < θ²/4), but along the dynamics
θ dt v_k a_k = θ/2 (v_{k+1}² − v_k²) − θ dt²/2 a_k², so
    dt Σ e = dt Σ (α + βv + γv² + (η − θ dt/2) a²) + θ/2 v_N² − θ/2 v_0²,
a convex, diagonal quadratic. The QP below uses that form; IPOPT gets the original one.

Everything that changes from one call to the next is a bound (initial state, stop-line
upper bounds before the departure step, the terminal state at the arrival step) or a value
of the diagonal H and of g (the speed-tracking selection weights). The sparsity never
changes, so the solver is built once and reused with warm starts.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from eco_common.fuel import FuelModel

from eco_planner_pkg.plugin_api import PlannerLimits

NX, NU = 3, 1
STAGE = NX + NU
VIOLATION_TOL = 1e-3   # accepted bound / dynamics residual of a solution (m, m/s, m/s²)
CLEAR_MARGIN = 0.01    # m past the stop line that counts as "crossed"
N_TARGETS = 9


@dataclass(frozen=True)
class OcpSettings:
    horizon_steps: int = 360
    w_speed: float = 0.05       # per (m/s)² s, speed tracking after the departure step
    w_jerk: float = 1e-6        # per (m/s³)², keeps the jerk block of H positive definite
    cost_scale: float = 1e4     # fuel rates are ~1e-3: scale the objective for the solver
    qp_solver: str = 'hpipm'
    tol: float = 3e-4           # residual tolerances of the QP solver
    iter_max: int = 50
    mu0: float = 0.0            # HPIPM initial barrier parameter (0: HPIPM's default)
    w_arrival_speed: float = 0.1  # per m/s: reward of the speed at the arrival step


@dataclass(frozen=True)
class OcpTargets:
    """What a call asks for. Steps are grid indices (time now + k dt).

    k_arrival: the vehicle is at the stop line at this step, with speed in
    [v_arrival_lo, v_arrival_hi]; None means no stop-line crossing in the horizon.
    k_depart: until this step (exclusive) the vehicle stays at or before the stop line;
    0 means the stop line is not constrained at all (already passed).
    k_track: from this step on the speed-tracking term is active (None: from k_depart).
    k_clear: from this step on the vehicle must be past the stop line (the window closes);
    None: no such bound.
    """
    s0: float
    v0: float
    a0: float
    k_arrival: int | None
    v_arrival_lo: float
    v_arrival_hi: float
    k_depart: int
    k_track: int | None = None
    k_clear: int | None = None

    @property
    def track_from(self) -> int:
        return self.k_depart if self.k_track is None else self.k_track


@dataclass
class OcpSolution:
    success: bool
    status: str
    solve_ms: float
    iterations: int
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    raw: np.ndarray
    dm: object = None   # the solution as a CasADi DM (warm start without conversion)


class ArrivalProblem:
    """Layout, fixed matrices, and per-call bounds and weights of the problem."""

    def __init__(self, limits: PlannerLimits, fuel: FuelModel, settings: OcpSettings):
        self.limits = limits
        self.fuel = fuel
        self.settings = settings
        n = settings.horizon_steps
        self.N = n
        self.nv = n * STAGE + NX
        stage = np.arange(n + 1) * STAGE
        self.i_s = stage
        self.i_v = stage + 1
        self.i_a = stage + 2
        self.i_j = stage[:-1] + 3
        self.A = self._dynamics()
        dt, f = limits.dt, fuel
        h = np.zeros(self.nv)
        g = np.zeros(self.nv)
        h[self.i_v[:-1]] = 2 * dt * f.gamma
        h[self.i_v[-1]] = f.theta              # the boundary term θ/2 v_N²
        h[self.i_a[:-1]] = 2 * dt * (f.eta - f.theta * dt / 2)
        h[self.i_j] = 2 * settings.w_jerk
        g[self.i_v[:-1]] = dt * f.beta
        self.h_fuel = h
        self.g_fuel = g
        self.H_sparsity = ca.Sparsity.diag(self.nv)

    def _dynamics(self) -> ca.DM:
        dt = self.limits.dt
        rows, cols, vals = [], [], []
        for k in range(self.N):
            r = k * NX
            xs, xn, ju = k * STAGE, (k + 1) * STAGE, k * STAGE + 3
            entries = [(r, xs, 1.0), (r, xs + 1, dt), (r, xs + 2, dt * dt / 2), (r, xn, -1.0),
                       (r + 1, xs + 1, 1.0), (r + 1, xs + 2, dt), (r + 1, xn + 1, -1.0),
                       (r + 2, xs + 2, 1.0), (r + 2, ju, dt), (r + 2, xn + 2, -1.0)]
            for rr, cc, vv in entries:
                rows.append(rr)
                cols.append(cc)
                vals.append(vv)
        sp = ca.Sparsity.triplet(self.N * NX, self.nv, rows, cols)
        # triplet() sorts entries column-major; place the values to match
        order = np.lexsort((np.array(rows), np.array(cols)))
        return ca.DM(sp, np.array(vals)[order])

    def speed_weights(self, k_from: int) -> np.ndarray:
        """Per-stage weight of the speed-tracking term (zero before step k_from)."""
        w = np.zeros(self.N + 1)
        w[min(max(k_from, 0), self.N + 1):] = self.settings.w_speed * self.limits.dt
        return w

    def h_g(self, targets: OcpTargets) -> tuple[np.ndarray, np.ndarray]:
        w = self.speed_weights(targets.track_from)
        h = self.h_fuel.copy()
        g = self.g_fuel.copy()
        h[self.i_v] += 2 * w
        g[self.i_v] += -2 * w * self.limits.v_exp
        if targets.k_arrival is not None and 0 < targets.k_arrival <= self.N:
            g[self.i_v[targets.k_arrival]] -= self.settings.w_arrival_speed
        return h, g

    def bounds(self, t: OcpTargets) -> tuple[np.ndarray, np.ndarray]:
        lim = self.limits
        n = self.N
        far = t.s0 + lim.v_max * (n + 1) * lim.dt + 1.0   # finite: HPIPM boxes every variable
        lb = np.empty(self.nv)
        ub = np.empty(self.nv)
        lb[self.i_s] = t.s0 - 1e-3
        ub[self.i_s] = far
        k_hold = min(max(t.k_depart, 0), n + 1)
        ub[self.i_s[:k_hold]] = np.maximum(lim.stop_line, t.s0)
        if t.k_clear is not None and t.k_clear <= n:
            lb[self.i_s[max(t.k_clear, 1):]] = lim.stop_line + CLEAR_MARGIN
        lb[self.i_v] = 0.0
        ub[self.i_v] = lim.v_max
        lb[self.i_a] = lim.a_min
        ub[self.i_a] = lim.a_max
        lb[self.i_j] = lim.j_min
        ub[self.i_j] = lim.j_max
        x0 = (t.s0, min(max(t.v0, 0.0), lim.v_max), min(max(t.a0, lim.a_min), lim.a_max))
        lb[0:NX] = x0
        ub[0:NX] = x0
        if t.k_arrival is not None and 0 < t.k_arrival <= n:
            k = t.k_arrival
            lb[self.i_s[k]] = ub[self.i_s[k]] = lim.stop_line
            lb[self.i_v[k]] = max(t.v_arrival_lo, 0.0)
            ub[self.i_v[k]] = min(t.v_arrival_hi, lim.v_max)
        return lb, ub

    def split(self, x: np.ndarray):
        return x[self.i_s], x[self.i_v], x[self.i_a], x[self.i_j]

    def fuel_of(self, x: np.ndarray) -> float:
        """Fuel dt Σ e(v_k, a_k) over the horizon, in the original (indefinite) form."""
        _, v, a, _ = self.split(x)
        return float(self.limits.dt * np.sum(self.fuel.rate(v[:-1], a[:-1])))

    def violation(self, x: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> float:
        """Largest bound or dynamics violation of a candidate solution."""
        s, v, a, j = self.split(x)
        dt = self.limits.dt
        gaps = (np.abs(s[1:] - s[:-1] - v[:-1] * dt - a[:-1] * dt * dt / 2),
                np.abs(v[1:] - v[:-1] - a[:-1] * dt), np.abs(a[1:] - a[:-1] - j * dt))
        return float(max(np.max(lb - x), np.max(x - ub), *(np.max(g) for g in gaps), 0.0))

    def guess_from(self, s, v, a) -> np.ndarray:
        """A full variable vector from sampled s, v, a (jerk by differences)."""
        n = self.N + 1
        s, v, a = (np.asarray(arr, dtype=float)[:n] for arr in (s, v, a))
        if len(s) < n:  # a plan cut at exit_s: continue at its last speed
            extra = np.arange(1, n - len(s) + 1) * self.limits.dt
            s = np.concatenate([s, s[-1] + v[-1] * extra])
            v = np.concatenate([v, np.full(len(extra), v[-1])])
            a = np.concatenate([a, np.zeros(len(extra))])
        x = np.zeros(self.nv)
        x[self.i_s], x[self.i_v], x[self.i_a] = s, v, a
        x[self.i_j] = np.clip(np.diff(a) / self.limits.dt, self.limits.j_min, self.limits.j_max)
        return x

    def shift(self, x: np.ndarray, steps: int) -> np.ndarray:
        """Warm start for a call `steps` grid steps later: drop the first stages, repeat the last."""
        if steps <= 0:
            return x
        steps = min(steps, self.N)
        body = x[: self.N * STAGE].reshape(self.N, STAGE)
        last = np.concatenate([x[self.N * STAGE:], [0.0]])
        shifted = np.vstack([body[steps:], np.tile(last, (steps, 1))])
        return np.concatenate([shifted.ravel(), x[self.N * STAGE:]])


class QpBackend:
    """The convex QP with a structure-exploiting CasADi conic solver (default HPIPM).

    Converting a 1400-element numpy vector into a CasADi DM costs ~0.2 ms, more than a
    solver iteration, so the per-call bounds, H and g are computed by a CasADi Function from
    nine numbers (OcpTargets) and the previous solution, which stays a DM throughout.
    """

    def __init__(self, problem: ArrivalProblem):
        self.p = problem
        st = problem.settings
        opts: dict = {'error_on_fail': False}
        if st.qp_solver == 'hpipm':
            n = problem.N
            opts.update({'N': n, 'nx': [NX] * (n + 1), 'nu': [NU] * n + [0], 'ng': [0] * (n + 1),
                         'hpipm': {'mode': 'speed_abs', 'iter_max': st.iter_max,
                                   'res_g_max': st.tol, 'res_b_max': st.tol,
                                   'res_d_max': st.tol, 'res_m_max': st.tol,
                                   'warm_start': 1}})
            if st.mu0 > 0:
                opts['hpipm']['mu0'] = st.mu0
        elif st.qp_solver == 'osqp':
            opts.update({'osqp': {'verbose': False, 'eps_abs': st.tol, 'eps_rel': st.tol,
                                  'max_iter': 100 * st.iter_max, 'polish': False},
                         'warm_start_primal': True})
        self.solver = ca.conic('eco_arrival_qp', st.qp_solver,
                               {'h': problem.H_sparsity, 'a': problem.A.sparsity()}, opts)
        self._inputs = _input_function(problem)
        self._shift_one = _shift_function(problem)

    def shift_one(self, x: ca.DM) -> ca.DM:
        return self._shift_one(x)

    def solve(self, targets: OcpTargets, warm) -> OcpSolution:
        """Solve; `warm` is a DM (kept from the last call) or a numpy vector or None."""
        p = self.p
        lim = p.limits
        if warm is None:
            warm = ca.DM.zeros(p.nv)
        elif not isinstance(warm, ca.DM):
            warm = ca.DM(np.asarray(warm, dtype=float))
        t0 = time.perf_counter()
        H, g, lbx, ubx, x0 = self._inputs(_target_vector(targets, lim), warm)
        res = self.solver(h=H, g=g, a=p.A, lbx=lbx, ubx=ubx, lba=0.0, uba=0.0, x0=x0)
        solve_ms = (time.perf_counter() - t0) * 1e3
        stats = self.solver.stats()
        x_dm = res['x']
        x = x_dm.full().ravel()
        sol = _solution(p, x, None, None, bool(stats.get('success', False)),
                        str(stats.get('return_status', '')), solve_ms,
                        int(stats.get('iter_count', -1) or -1), targets)
        sol.dm = x_dm
        return sol


# Building the conic solver and its input functions takes ~60 ms, as long as 30 solves; a
# lockstep sweep configures a planner per run, mostly with the same problem. A solver is a
# pure function of its inputs (each call gets its bounds, weights and warm start), so runs
# share one per (limits, fuel model, settings); test_sweep.py checks that a run's row does
# not depend on the runs before it in the process.
_QP_BACKENDS: dict[tuple, QpBackend] = {}


def qp_backend(problem: ArrivalProblem) -> QpBackend:
    """The QpBackend of this problem, built once per process."""
    key = (problem.limits, problem.fuel, problem.settings)
    backend = _QP_BACKENDS.get(key)
    if backend is None:
        backend = _QP_BACKENDS[key] = QpBackend(problem)
    return backend


def _target_vector(t: OcpTargets, lim: PlannerLimits) -> list[float]:
    k_arr = t.k_arrival if t.k_arrival is not None else -1
    return [t.s0, min(max(t.v0, 0.0), lim.v_max), min(max(t.a0, lim.a_min), lim.a_max),
            float(k_arr), max(t.v_arrival_lo, 0.0), min(t.v_arrival_hi, lim.v_max),
            float(t.k_depart), float(t.track_from),
            float(t.k_clear) if t.k_clear is not None else 1e9]


def _input_function(p: ArrivalProblem) -> ca.Function:
    """(targets[9], warm start) -> (H, g, lbx, ubx, clipped warm start), the numpy
    ArrivalProblem.bounds / h_g written as one CasADi expression graph."""
    lim, st = p.limits, p.settings
    idx = np.arange(p.nv)
    stage = ca.DM(idx // STAGE)
    comp = idx % STAGE
    is_s, is_v, is_a, is_j = (ca.DM((comp == c).astype(float)) for c in range(STAGE))
    par = ca.MX.sym('targets', N_TARGETS)
    warm = ca.MX.sym('warm', p.nv)
    s0, v0, a0, k_arr, v_lo, v_hi, k_dep, k_track, k_clear = (par[i] for i in range(N_TARGETS))
    w = lim.dt * st.w_speed * (stage >= k_track) * is_v
    at_arrival = (stage == k_arr) * (k_arr > 0)
    h = (ca.DM(p.h_fuel) + 2 * w) * st.cost_scale
    g = (ca.DM(p.g_fuel) - 2 * w * lim.v_exp
         - st.w_arrival_speed * at_arrival * is_v) * st.cost_scale
    far = s0 + lim.v_max * (p.N + 1) * lim.dt + 1.0
    k_hold = ca.fmin(ca.fmax(k_dep, 0), p.N + 1)
    ub_s = ca.if_else(stage < k_hold, ca.fmax(lim.stop_line, s0), far)
    lb_s = ca.if_else(stage >= ca.fmax(k_clear, 1), lim.stop_line + CLEAR_MARGIN, s0 - 1e-3)
    lb = is_s * lb_s + is_a * lim.a_min + is_j * lim.j_min
    ub = is_s * ub_s + is_v * lim.v_max + is_a * lim.a_max + is_j * lim.j_max
    lb = ca.if_else(at_arrival * is_s, lim.stop_line, lb)
    ub = ca.if_else(at_arrival * is_s, lim.stop_line, ub)
    lb = ca.if_else(at_arrival * is_v, v_lo, lb)
    ub = ca.if_else(at_arrival * is_v, v_hi, ub)
    first = ca.DM((idx < NX).astype(float))
    x0 = ca.vertcat(s0, v0, a0, ca.DM.zeros(p.nv - NX))
    lb = ca.if_else(first, x0, lb)
    ub = ca.if_else(first, x0, ub)
    fn = ca.Function('eco_arrival_inputs', [par, warm],
                     [ca.diag(h), g, lb, ub, ca.fmin(ca.fmax(warm, lb), ub)])
    return fn.expand()  # SX evaluation of these elementwise ops is several times faster


def _shift_function(p: ArrivalProblem) -> ca.Function:
    """Warm start one step later: drop stage 0, repeat the last stage (jerk 0)."""
    x = ca.MX.sym('x', p.nv)
    body = x[STAGE: p.N * STAGE]
    last = x[p.N * STAGE:]
    shifted = ca.vertcat(body, last, ca.MX.zeros(1), last)
    return ca.Function('eco_arrival_shift', [x], [shifted]).expand()


class IpoptBackend:
    """The same problem for IPOPT with the original fuel objective, built once.

    Used as the benchmark's built-once NLP variant and, with tol 1e-8, as the tightly
    converged reference the QP's fuel is compared against.
    """

    def __init__(self, problem: ArrivalProblem, tol: float = 1e-8, max_iter: int = 3000):
        self.p = problem
        st = problem.settings
        lim, f = problem.limits, problem.fuel
        x = ca.MX.sym('x', problem.nv)
        w = ca.MX.sym('w', problem.N + 1)      # speed-tracking weights per stage
        sel = ca.MX.sym('sel', problem.N + 1)  # 1 at the arrival step (speed reward)
        v = x[problem.i_v.tolist()]
        a = x[problem.i_a.tolist()]
        j = x[problem.i_j.tolist()]
        vk, ak = v[:-1], a[:-1]
        fuel = lim.dt * ca.sum1(f.alpha + f.beta * vk + f.gamma * vk ** 2
                                + f.theta * vk * ak + f.eta * ak ** 2)
        track = ca.sum1(w * (v - lim.v_exp) ** 2)
        reward = st.w_arrival_speed * ca.dot(sel, v)
        cost = st.cost_scale * (fuel + track + st.w_jerk * ca.sumsqr(j) - reward)
        g = ca.mtimes(ca.MX(problem.A), x)
        opts = {'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
                'ipopt.tol': tol, 'ipopt.max_iter': max_iter, 'error_on_fail': False,
                'ipopt.hessian_constant': 'yes', 'ipopt.jac_c_constant': 'yes',
                'ipopt.jac_d_constant': 'yes', 'ipopt.warm_start_init_point': 'yes'}
        self.solver = ca.nlpsol('eco_arrival_nlp', 'ipopt',
                                {'x': x, 'p': ca.vertcat(w, sel), 'f': cost, 'g': g}, opts)
        self._lam = None

    def solve(self, targets: OcpTargets, warm: np.ndarray | None) -> OcpSolution:
        p = self.p
        lb, ub = p.bounds(targets)
        sel = np.zeros(p.N + 1)
        if targets.k_arrival is not None and 0 < targets.k_arrival <= p.N:
            sel[targets.k_arrival] = 1.0
        args = dict(p=np.concatenate([p.speed_weights(targets.track_from), sel]),
                    lbx=lb, ubx=ub, lbg=0.0, ubg=0.0,
                    x0=np.clip(warm, lb, ub) if warm is not None else (lb + ub) / 2)
        t0 = time.perf_counter()
        res = self.solver(**args)
        solve_ms = (time.perf_counter() - t0) * 1e3
        stats = self.solver.stats()
        x = np.asarray(res['x']).ravel()
        return _solution(p, x, lb, ub, bool(stats.get('success', False)),
                         str(stats.get('return_status', '')), solve_ms,
                         int(stats.get('iter_count', -1)), targets)


def _solution(p: ArrivalProblem, x, lb, ub, success, status, solve_ms, iters,
              targets: OcpTargets | None = None) -> OcpSolution:
    """Package a solver result; a non-finite or constraint-violating one is a failure."""
    if lb is None:
        lb, ub = p.bounds(targets)
    if not np.all(np.isfinite(x)):
        success, status = False, status + ':non_finite'
    elif success and p.violation(x, lb, ub) > VIOLATION_TOL:
        success, status = False, status + ':constraint_violation'
    s, v, a, j = p.split(x)
    return OcpSolution(success, status, solve_ms, iters, s.copy(), v.copy(), a.copy(),
                       j.copy(), x)


def arrival_step(t_arrival: float, now: float, dt: float) -> int:
    """Grid step of an arrival: rounded up, so that the crossing is never early."""
    return int(math.ceil((t_arrival - now) / dt - 1e-6))
