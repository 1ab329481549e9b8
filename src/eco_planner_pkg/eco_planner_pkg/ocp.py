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
upper bounds before the departure step, the terminal state at the arrival step, the
following rule's bound per stage) or a value of the diagonal H and of g (the
speed-tracking selection weights). The sparsity never changes, so the solver is built
once and reused with warm starts.

The vehicle ahead (car following). One general (linear) constraint per stage k = 0..N,

    s_k + h v_k <= u_k,   u_k = max(s_lead(t_k) - d0, s^B_k + h v^B_k + LEAD_SLACK_M),

with d0, h eco_common.lead's FOLLOW_MIN_GAP_M, FOLLOW_TIME_GAP_S. It is linear in (s, v),
so the QP stays convex, and it couples only the state of its own stage, so it is HPIPM's
stage-wise C x_k row (ng = 1 per stage; `constraint_rows` gives the layout CasADi's hpipm
interface wants: per stage k < N its NX dynamics rows, then its ng rows; stage N's ng rows
last). (s^B, v^B) is `braking`: the fastest jerk- and acceleration-limited stop from the
start state in the discrete model. It is itself a solution of every stage's relaxed bound,
so the problem stays feasible when the start already breaks the rule (a cut-in) or a lead
brakes harder than the ego can: where even full braking cannot keep the rule, the plan
must do no worse than full braking (within LEAD_SLACK_M, which also keeps the feasible set
from collapsing onto that single trajectory, what an interior-point method cannot
handle); wherever full braking keeps the rule with LEAD_SLACK_M to spare, u_k is the rule
itself. Without a lead u_k is the `far` bound (implied by s <= far and v <= v_max): the
row is inactive. The QP backend leaves the rows out altogether when there is no lead
(QpBackend: a second solver, built once as well).
"""
from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from eco_common.fuel import FuelModel
from eco_common.lead import FOLLOW_MIN_GAP_M, FOLLOW_TIME_GAP_S

from eco_planner_pkg.plugin_api import PlannerLimits

NX, NU = 3, 1
STAGE = NX + NU
VIOLATION_TOL = 1e-3   # accepted bound / dynamics residual of a solution (m, m/s, m/s²)
CLEAR_MARGIN = 0.01    # m past the stop line that counts as "crossed"
N_TARGETS = 10
NG = 1                 # general constraint rows per stage: the following rule
LEAD_SLACK_M = 0.05    # m the relaxed following bound leaves above full braking
# The following rows' lower bound is s0 - this (inactive). A floor close to the rows'
# values (s0 - 1 was tried) stalled HPIPM from some shifted warm starts (50 iterations
# and more where the problem without the rows took 8); far below, it takes the same 8.
LEAD_ROW_FLOOR = 1e4
STANDSTILL_MARGIN = 0.05   # m/s the release of a start deceleration keeps above rest
HPIPM_MAX_ITER = '1'       # HPIPM's return status: stopped on its iteration cap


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
    fine_steps: int = 360       # stages of dt at the start of the horizon (grid_steps)
    coarse_steps: int = 1       # the stages after them, in steps of dt (1: uniform)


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
    s_arrival: the position at k_arrival (None: the stop line); a stop short of the line,
    behind a lead standing before it at the horizon's end.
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
    s_arrival: float | None = None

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
    rows: str = ''      # with a lead: 'active' (solved with the following rows) or
    #                     'inactive' (solved without them, and it keeps them)


def motion(tau, held) -> np.ndarray:
    """(..., 3, 4): (s, v, a) at time tau into a stage from its node's (s, v, a, j), the one
    definition of the model's motion within a stage. A stage that holds its jerk (held 1:
    a coarse stage) moves a linearly; a stage of one step (held 0) holds a, and its jerk
    acts at the next node only (the dynamics add j dt to a there)."""
    tau = np.asarray(tau, dtype=float)
    held = np.broadcast_to(np.asarray(held, dtype=float), tau.shape)
    m = np.zeros(tau.shape + (NX, STAGE))
    m[..., 0, 0] = m[..., 1, 1] = m[..., 2, 2] = 1.0
    m[..., 0, 1] = m[..., 1, 2] = tau
    m[..., 0, 2] = tau * tau / 2
    m[..., 0, 3] = held * tau ** 3 / 6
    m[..., 1, 3] = held * tau * tau / 2
    m[..., 2, 3] = held * tau
    return m


class ArrivalProblem:
    """Layout, fixed matrices, and per-call bounds and weights of the problem."""

    def __init__(self, limits: PlannerLimits, fuel: FuelModel, settings: OcpSettings,
                 phase: int | None = None):
        self.limits = limits
        self.fuel = fuel
        self.settings = settings
        self.steps = settings.horizon_steps       # the horizon, in steps of dt
        self.uniform = is_uniform(settings)
        self.phase = 1 if self.uniform else (settings.coarse_steps if phase is None else phase)
        self.node_steps = grid_steps(settings, self.phase)
        self._node_list = self.node_steps.tolist()
        self._shift_dms: dict[int, ca.Function] = {}   # old phase -> one-step shift
        self.dts = np.diff(self.node_steps) * limits.dt    # stage lengths, s
        # A stage of several steps holds its jerk (constant jerk, a linear in time), so that
        # the plan on the dt grid keeps the jerk bound; a stage of one step is today's
        # model (its acceleration held for the step, which is the dt grid itself).
        self.coarse = np.diff(self.node_steps) >= 2
        t = self.dts
        # x_{k+1} = F_k (s, v, a, j)_k per stage: the motion over the stage, and on a stage
        # of one step the jerk's step of a at its end
        self._step_matrices = motion(t, self.coarse)
        self._step_matrices[:, 2, 3] = t
        # the speed term's weight per node: its stage's length (the last node: dt)
        self.node_dt = np.append(self.dts, limits.dt)
        n = len(self.dts)
        self.N = n
        # the dt grid a plan is published on: per step its node (at or before) and the time
        # since it (0 at a node, so a uniform grid's plan is its solution unchanged)
        out = np.arange(self.steps + 1)
        self._out_node = np.searchsorted(self.node_steps, out, side='right') - 1
        self._out_tau = (out - self.node_steps[self._out_node]) * limits.dt
        self._out_motion = motion(self._out_tau, self._held(self._out_node))
        self.nv = n * STAGE + NX
        stage = np.arange(n + 1) * STAGE
        self.i_s = stage
        self.i_v = stage + 1
        self.i_a = stage + 2
        self.i_j = stage[:-1] + 3
        self.A = self._constraints(np.arange(n * NX), None)   # the dynamics alone
        # the following rule at every step of the dt grid: stage k has a row per step it
        # spans (its slots: the most steps stage k spans in any phase, the others inactive,
        # so that every phase has one sparsity), node N one
        self.row_slots = rule_slots(settings)
        self.dyn_rows, self.lead_rows = constraint_rows(n, self.row_slots)
        self.na = n * NX + len(self.lead_rows)
        # per lead row: the dt step it judges (-1: an inactive slot) and its time since
        # its stage's node
        self.row_step = np.full(len(self.lead_rows), -1)
        self.row_tau = np.zeros(len(self.lead_rows))
        r = 0
        for k in range(n + 1):
            spans = 1 if k == n else int(self.node_steps[k + 1] - self.node_steps[k])
            for m in range(int(self.row_slots[k])):
                if m < spans:
                    self.row_step[r] = self.node_steps[k] + m
                    self.row_tau[r] = m * limits.dt
                r += 1
        self.A_lead = self._constraints(self.dyn_rows, self.lead_rows)
        dt, f = self.dts, fuel
        h = np.zeros(self.nv)
        g = np.zeros(self.nv)
        h[self.i_v[:-1]] = 2 * dt * f.gamma
        h[self.i_v[-1]] = f.theta              # the boundary term θ/2 v_N²
        h[self.i_a[:-1]] = 2 * dt * (f.eta - f.theta * dt / 2)
        h[self.i_j] = 2 * settings.w_jerk
        g[self.i_v[:-1]] = dt * f.beta
        self.h_fuel, self.g_fuel = h, g
        self.H_sparsity = ca.Sparsity.diag(self.nv)
        if not self.uniform:
            self._coarse_objective()

    def _stage_samples(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """L_v, L_a (c x 3): (v, a) at stage k's dt steps as linear maps of (v_k, a_k, j_k)."""
        c = int(self.node_steps[k + 1] - self.node_steps[k])
        m = motion(np.arange(c) * self.limits.dt, self.coarse[k])
        return m[:, 1, 1:], m[:, 2, 1:]

    def _coarse_objective(self) -> None:
        """The objective on a grid with stages of several steps: the dt grid's own sums.

        Per stage k, over its dt steps m (v_m, a_m linear in z_k = (v_k, a_k, j_k)):
            fuel     dt Σ_m (α + β v_m + γ v_m² + (η − θ dt/2) a_m²), and θ/2 (v_N² − v_0²)
            tracking dt Σ_m w (v_m − v_exp)², from the tracking's first node on
        θ v a is taken by its integral along the motion (the boundary term) less θ dt/2
        Σ dt a²: exact on a stage of one step (today's identity), the dt grid's sum to
        within θ dt j² terms on a longer one; convex for η > θ dt / 2 as today. Each stage
        is a 3 x 3 block of H (its v, a, j: HPIPM's Q, S, R), the same sparsity for every
        phase (a stage of one step has zeros off the diagonal).
        """
        f, dt, n = self.fuel, self.limits.dt, self.N
        h = np.zeros(self.nv)
        g = np.zeros(self.nv)
        h_track = np.zeros(self.nv)
        g_track = np.zeros(self.nv)      # per unit v_exp
        first = self.settings.fine_steps
        pairs = [(1, 2), (1, 3), (2, 3)]   # (v, a), (v, j), (a, j) within a stage
        off, off_track = [], []
        for k in range(n):
            l_v, l_a = self._stage_samples(k)
            fv, fa, lv = dt * l_v.T @ l_v, dt * l_a.T @ l_a, dt * l_v.sum(axis=0)
            block = 2 * (f.gamma * fv + (f.eta - f.theta * dt / 2) * fa)
            track = 2 * self.settings.w_speed * fv
            idx = k * STAGE + np.arange(1, STAGE)      # v_k, a_k, j_k
            h[idx] += np.diag(block)
            g[idx] += f.beta * lv
            h_track[idx] += np.diag(track)
            g_track[idx] += -2 * self.settings.w_speed * lv
            if k >= first:
                off += [block[i - 1, j - 1] for i, j in pairs]
                off_track += [track[i - 1, j - 1] for i, j in pairs]
        h[self.i_v[-1]] = f.theta               # the boundary term θ/2 v_N²
        h[self.i_j] += 2 * self.settings.w_jerk
        h_track[self.i_v[-1]] = 2 * self.settings.w_speed * dt   # the last node's, as today
        g_track[self.i_v[-1]] = -2 * self.settings.w_speed * dt
        self.h_fuel, self.g_fuel = h, g
        self.h_track, self.g_track = h_track, g_track
        # H's entries off the diagonal, per stage from fine_steps on, in the order `pairs`
        self.off_fuel, self.off_track = np.array(off), np.array(off_track)
        ks = np.arange(first, n)
        self.off_stage = np.repeat(ks, len(pairs))
        lower = [(k * STAGE + j, k * STAGE + i) for k in ks for i, j in pairs]
        rows = [r for r, _ in lower] + [c for _, c in lower]
        cols = [c for _, c in lower] + [r for r, _ in lower]
        self._off_sparsity = ca.Sparsity.triplet(self.nv, self.nv, rows, cols)
        # the off-diagonal values in that sparsity's (column-major) order: entry e of the
        # list rows/cols is value e % len(lower)
        order = np.lexsort((np.array(rows), np.array(cols)))
        self._off_order = np.array(order) % len(lower)
        self.H_sparsity = ca.Sparsity.diag(self.nv) + self._off_sparsity

    def sample_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """(M_v, M_a): v and a on the dt grid's steps 0..H-1 as M x."""
        m_v = np.zeros((self.steps, self.nv))
        m_a = np.zeros((self.steps, self.nv))
        row = 0
        for k in range(self.N):
            l_v, l_a = self._stage_samples(k)
            idx = k * STAGE + np.arange(1, STAGE)
            m_v[row:row + len(l_v), idx] = l_v
            m_a[row:row + len(l_a), idx] = l_a
            row += len(l_v)
        return m_v, m_a

    def _constraints(self, dyn_rows: np.ndarray, lead_rows: np.ndarray | None) -> ca.DM:
        """The dynamics rows (= 0) and, with lead_rows, the following rule's rows
        (s_k + h v_k <= u_k), at the given row indices."""
        rows, cols, vals = [], [], []
        # the entries of F_k a stage can have: today's on a stage of one step; the jerk's in
        # s and v too on one that can be coarse (structural zeros on a stage of one step,
        # so that every phase has one sparsity)
        today = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2), (2, 3)]
        for k in range(self.N):
            r = int(dyn_rows[k * NX])
            xs, xn = k * STAGE, (k + 1) * STAGE
            pattern = today + ([(0, 3), (1, 3)] if not self.uniform
                               and k >= self.settings.fine_steps else [])
            f = self._step_matrices[k]
            entries = [(r + i, xs + j, float(f[i, j])) for i, j in pattern]
            entries += [(r + i, xn + i, -1.0) for i in range(NX)]
            for rr, cc, vv in entries:
                rows.append(rr)
                cols.append(cc)
                vals.append(vv)
        h = FOLLOW_TIME_GAP_S
        first = 0
        for k in range(self.N + 1 if lead_rows is not None else 0):
            slots = int(self.row_slots[k])
            for e in range(first, first + slots):
                r = int(lead_rows[e])
                rows += [r, r]
                cols += [int(self.i_s[k]), int(self.i_v[k])]
                if self.uniform:
                    vals += [1.0, h]
                    continue
                # s + h v at tau into the stage (its own motion; 0 on an inactive slot)
                m = motion(self.row_tau[e], self._held(k))
                coef = float(self.row_step[e] >= 0) * (m[0] + h * m[1])
                vals += [float(coef[0]), float(coef[1])]
                if k < self.N:
                    rows += [r, r]
                    cols += [int(self.i_a[k]), int(self.i_j[k])]
                    vals += [float(coef[2]), float(coef[3])]
            first += slots
        n_rows = len(dyn_rows) + (0 if lead_rows is None else len(lead_rows))
        sp = ca.Sparsity.triplet(n_rows, self.nv, rows, cols)
        # triplet() sorts entries column-major; place the values to match
        order = np.lexsort((np.array(rows), np.array(cols)))
        return ca.DM(sp, np.array(vals)[order])

    def node_at_or_after(self, k: int) -> int:
        """The first node at step k or later (N + 1 past the horizon)."""
        return bisect.bisect_left(self._node_list, k)

    def node_at_or_before(self, k: int) -> int:
        """The last node at step k or before."""
        return bisect.bisect_right(self._node_list, k) - 1

    def node_times(self, now: float) -> np.ndarray:
        """The nodes' times for a call at `now`."""
        return now + self.limits.dt * self.node_steps

    def nodes(self, t: OcpTargets) -> tuple[int, int, int, int | None]:
        """The targets' steps as node indices: (arrival, depart, track, clear).

        On a uniform grid each is its step. On a coarse stage the rounding keeps the
        target's side: the arrival, the end of the hold and the start of the tracking at
        the first node at or after their step (never early), the clearing at the last
        node at or before its step (never late), but after the arrival and the hold (a
        stage that holds both is cleared at its end). arrival -1: none in the horizon;
        clear None: no such bound.
        """
        h = self.steps
        k_arr = -1
        if t.k_arrival is not None and 0 < t.k_arrival <= h:
            k_arr = self.node_at_or_after(t.k_arrival)
        k_dep = self.node_at_or_after(min(max(t.k_depart, 0), h + 1))
        k_track = self.node_at_or_after(t.track_from)
        k_clear = None
        if t.k_clear is not None and t.k_clear <= h:
            k_clear = max(self.node_at_or_before(t.k_clear), 1, k_arr + 1, k_dep)
        return k_arr, k_dep, k_track, k_clear

    def speed_weights(self, k_from: int) -> np.ndarray:
        """Per-node weight of the speed-tracking term (zero before node k_from)."""
        w = self.settings.w_speed * self.node_dt
        w[:min(max(k_from, 0), self.N + 1)] = 0.0
        return w

    def h_g(self, targets: OcpTargets) -> tuple[np.ndarray, np.ndarray]:
        """H (dense) and g of a call, unscaled: the numpy form of the CasADi graph."""
        k_arr, _, k_track, _ = self.nodes(targets)
        if self.uniform:
            w = self.speed_weights(k_track)
            h = self.h_fuel.copy()
            g = self.g_fuel.copy()
            h[self.i_v] += 2 * w
            g[self.i_v] += -2 * w * self.limits.v_exp
            hessian = np.diag(h)
        else:
            on = (np.arange(self.nv) // STAGE) >= k_track   # stages from the tracking's node
            h = self.h_fuel + on * self.h_track
            g = self.g_fuel + on * self.g_track * self.limits.v_exp
            hessian = np.diag(h)
            off = self.off_fuel + (self.off_stage >= k_track) * self.off_track
            lower = self._off_sparsity.get_triplet()
            for e, (r, c) in enumerate(zip(*lower, strict=True)):
                hessian[r, c] = off[self._off_order[e]]
        if k_arr > 0:
            g[self.i_v[k_arr]] -= self.settings.w_arrival_speed
        return hessian, g

    def far(self, s0: float) -> float:
        """A finite position bound no plan reaches (HPIPM boxes every variable)."""
        lim = self.limits
        return s0 + lim.v_max * (self.steps + 1) * lim.dt + 1.0

    def bounds(self, t: OcpTargets) -> tuple[np.ndarray, np.ndarray]:
        lim = self.limits
        k_arr, k_hold, _, k_clear = self.nodes(t)
        lb = np.empty(self.nv)
        ub = np.empty(self.nv)
        lb[self.i_s] = t.s0 - 1e-3
        ub[self.i_s] = self.far(t.s0)
        ub[self.i_s[:k_hold]] = np.maximum(lim.stop_line, t.s0)
        if k_clear is not None:
            lb[self.i_s[k_clear:]] = lim.stop_line + CLEAR_MARGIN
        lb[self.i_v] = 0.0
        ub[self.i_v] = lim.v_max
        lb[self.i_a] = lim.a_min
        ub[self.i_a] = lim.a_max
        lb[self.i_j] = lim.j_min
        ub[self.i_j] = lim.j_max
        x0 = (t.s0, *start_state(t.v0, t.a0, lim))
        lb[0:NX] = x0
        ub[0:NX] = x0
        if k_arr > 0:
            k = k_arr
            lb[self.i_s[k]] = ub[self.i_s[k]] = (lim.stop_line if t.s_arrival is None
                                                 else t.s_arrival)
            lb[self.i_v[k]] = max(t.v_arrival_lo, 0.0)
            ub[self.i_v[k]] = min(t.v_arrival_hi, lim.v_max)
        return lb, ub

    def row_bounds(self, t: OcpTargets, lead_ub: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
        """lba, uba of the constraint rows: the dynamics = 0; the following rule between
        an inactive lower bound and min(lead_ub, far + h v_max) (far without a lead)."""
        lim = self.limits
        far = self.far(t.s0)
        lba = np.zeros(self.na)
        uba = np.zeros(self.na)
        lba[self.lead_rows] = t.s0 - LEAD_ROW_FLOOR
        free = far + FOLLOW_TIME_GAP_S * lim.v_max
        bound = np.full(len(self.lead_rows), free)
        if lead_ub is not None:
            active = self.row_step >= 0
            bound[active] = np.minimum(np.asarray(lead_ub)[self.row_step[active]], free)
        uba[self.lead_rows] = bound
        return lba, uba

    def braking(self, s0: float, v0: float, a0: float) -> tuple[np.ndarray, np.ndarray]:
        """Full braking from the start state in the discrete model: s and v per stage.

        The acceleration falls at j_min per step to a_min and is released at j_max just in
        time to end at rest: each step takes the lowest acceleration from which a release
        at j_max still ends with v >= 0 (`release_accel`), so the release is exact and
        the vehicle stops with v = 0 (to rounding), not creeping on. This is a trajectory
        of the QP's own dynamics and bounds (v >= 0, a and j limits), which is what makes
        the relaxed following bound feasible. On the dt grid, as the rule's rows: a coarse
        stage's constant jerk follows it to within a few mm (below LEAD_SLACK_M).
        """
        lim, n = self.limits, self.steps
        v0, a0 = start_state(v0, a0, lim)   # the problem's own start
        dt = lim.dt
        down, up = lim.j_min * dt, lim.j_max * dt
        k = np.arange(n + 1)
        a = np.maximum(a0 + down * k, min(lim.a_min, a0))
        v_before = v0 + dt * np.concatenate(([0.0], np.cumsum(a[:-1])))
        short = v_before < release_loss(a, up, dt) - 1e-12
        short[0] = False  # the start state is fixed
        if short.any():
            r = int(np.argmax(short))
            a_r = min(max(a[r], release_accel(float(v_before[r]), up, dt)), a[r - 1] + up)
            a[r:] = np.minimum(a_r + up * (k[r:] - r), 0.0)
        v = v0 + dt * np.concatenate(([0.0], np.cumsum(a[:-1])))
        ds = v[:-1] * dt + a[:-1] * dt * dt / 2
        s = s0 + np.concatenate(([0.0], np.cumsum(np.maximum(ds, 0.0))))
        return s, np.maximum(v, 0.0)

    def lead_bounds(self, lead_s: np.ndarray, s0: float, v0: float, a0: float) -> np.ndarray:
        """u_m = max(lead_s_m - d0, full braking's s + h v + LEAD_SLACK_M) at every step m of
        the dt grid (0..H), from the lead's rear there and the start state: the following
        rule, relaxed where the start state cannot keep it (module doc)."""
        s_b, v_b = self.braking(s0, v0, a0)
        return np.maximum(np.asarray(lead_s, dtype=float) - FOLLOW_MIN_GAP_M,
                          s_b + FOLLOW_TIME_GAP_S * v_b + LEAD_SLACK_M)

    def split(self, x: np.ndarray):
        return x[self.i_s], x[self.i_v], x[self.i_a], x[self.i_j]

    def fuel_of(self, x: np.ndarray) -> float:
        """Fuel dt Σ e(v, a) of a solution over the horizon on the dt grid, in the original
        (indefinite) form (on a uniform grid: over its nodes)."""
        return self.planned_fuel(*self.on_dt_grid(x)[1:])

    def planned_fuel(self, v: np.ndarray, a: np.ndarray) -> float:
        """Fuel dt Σ e(v_m, a_m) of a plan sampled on the dt grid over the horizon (a
        uniform grid's solution gives fuel_of)."""
        return float(self.limits.dt * np.sum(self.fuel.rate(v[:-1], a[:-1])))

    def on_dt_grid(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s, v, a of a solution on the dt grid over the horizon: within a stage the model's
        own motion (its acceleration held), at the nodes the solution itself."""
        if self.uniform:
            s, v, a, _ = self.split(x)
            return s.copy(), v.copy(), a.copy()
        out = np.einsum('mij,mj->mi', self._out_motion, self.stages(x)[self._out_node])
        return out[:, 0], out[:, 1], out[:, 2]

    def stages(self, x: np.ndarray) -> np.ndarray:
        """(N + 1, 4): each node's (s, v, a, j), node N's jerk 0."""
        return np.append(x, 0.0).reshape(self.N + 1, STAGE)

    def _held(self, k) -> np.ndarray:
        """1 where node k's stage holds its jerk (a coarse stage), else 0 (node N too)."""
        k = np.asarray(k)
        return np.where(k < self.N, self.coarse[np.minimum(k, self.N - 1)], False)

    def violation(self, x: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                  lead_ub: np.ndarray | None = None) -> float:
        """Largest bound, dynamics or following-rule violation of a candidate solution."""
        n = self.N
        stages = x[:n * STAGE].reshape(n, STAGE)
        after = x[STAGE:].reshape(-1)
        after = np.append(after, 0.0).reshape(n, STAGE)[:, :NX]   # x_{k+1}, per stage
        gaps = np.abs(after - np.einsum('kij,kj->ki', self._step_matrices, stages))
        worst = max(float(np.max(np.maximum(lb - x, x - ub))), float(np.max(gaps)), 0.0)
        if lead_ub is not None:
            worst = max(worst, self.rule_excess(x, lead_ub))
        return worst

    def rule_excess(self, x: np.ndarray, lead_ub: np.ndarray) -> float:
        """The largest s + h v - u of a solution over the dt grid (> 0: it breaks the rule)."""
        s, v, _ = self.on_dt_grid(x)
        return float(np.max(s + FOLLOW_TIME_GAP_S * v - lead_ub))

    def guess_from(self, s, v, a) -> np.ndarray:
        """A full variable vector from s, v, a sampled on the dt grid (jerk by differences)."""
        n = self.steps + 1
        s, v, a = (np.asarray(arr, dtype=float)[:n] for arr in (s, v, a))
        if len(s) < n:  # a plan cut at exit_s: continue at its last speed
            extra = np.arange(1, n - len(s) + 1) * self.limits.dt
            s = np.concatenate([s, s[-1] + v[-1] * extra])
            v = np.concatenate([v, np.full(len(extra), v[-1])])
            a = np.concatenate([a, np.zeros(len(extra))])
        if not self.uniform:
            s, v, a = s[self.node_steps], v[self.node_steps], a[self.node_steps]
        x = np.zeros(self.nv)
        x[self.i_s], x[self.i_v], x[self.i_a] = s, v, a
        # a stage of zero length (grid_steps) holds the state: its jerk is 0
        jerk = np.divide(np.diff(a), self.dts, out=np.zeros(self.N), where=self.dts > 0)
        x[self.i_j] = np.clip(jerk, self.limits.j_min, self.limits.j_max)
        return x

    def shift_source(self, steps: int, old: ArrivalProblem | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Where each node of this grid lies in a solution on `old`'s grid (default this
        one) of a call `steps` dt steps before: the old node at or before it and the time
        since that node (past the horizon: the last node, 0)."""
        old = self if old is None else old
        q = self.node_steps + steps
        beyond = q >= old.steps
        k = np.where(beyond, old.N, np.searchsorted(old.node_steps, q, side='right') - 1)
        tau = np.where(beyond, 0.0, (q - old.node_steps[np.minimum(k, old.N)])
                       * self.limits.dt)
        return k, tau

    def shift(self, x: np.ndarray, steps: int, old: ArrivalProblem | None = None
              ) -> np.ndarray:
        """Warm start for a call `steps` dt steps after the one that solved x (on `old`'s
        grid, default this one): each node takes the old solution at its time (within a
        stage the model's motion, at a node the node; past the horizon the last node, jerk
        0). On a uniform grid: drop the first stages, repeat the last."""
        old = self if old is None else old
        if steps <= 0 and old is self:
            return x
        k, tau = self.shift_source(min(max(steps, 0), self.steps), old)
        src = old.stages(x)[k]
        state = np.einsum('mij,mj->mi', motion(tau, old._held(k)), src)
        return np.concatenate([state, src[:, 3:]], axis=1).ravel()[:self.nv]

    def shifted_dm(self, x: ca.DM, old: ArrivalProblem) -> ca.DM:
        """shift(x, 1, old) of a solution kept as a DM, without converting it (a sparse
        product, built by `prepare_shifts` for the usual old phases); None from another
        phase (an arrival that moved: the caller shifts the numpy solution, since building
        the product there would cost the call more than the conversion)."""
        fn = self._shift_dms.get(old.phase)
        return None if fn is None else fn(x)

    def prepare_shifts(self, olds) -> None:
        """Build the one-step shift matrices from those of `olds` a call one step later
        usually comes from: the same phase and the next one (the arrival, or the clock,
        one step nearer: phase_for)."""
        c = self.settings.coarse_steps
        usual = ({self.phase, min(self.phase + 1, phase_count(self.settings))}
                 | ({1} if self.phase == c else set()))
        self._shift_dms.update({old.phase: _shift_function(self, old) for old in olds
                                if old.phase in usual})

    def phase_for(self, targets: OcpTargets, now: float) -> int:
        """The grid phase (grid_steps) that puts a node on the targets' step that matters:
        the arrival, else the last step of the hold (a free arrival's first step at or
        after the green start: held at a node, the plan cannot cross between two nodes
        before it); without either in the coarse part, the coarse nodes on multiples of
        coarse_steps of the clock (so they stay put from call to call). 1 on a uniform
        grid."""
        st = self.settings
        if self.uniform:
            return 1
        f, c, h = st.fine_steps, st.coarse_steps, self.steps
        k = None
        if targets.k_arrival is not None and f < targets.k_arrival <= h:
            k = targets.k_arrival
        elif f < targets.k_depart - 1 <= h:
            k = targets.k_depart - 1
        if k is None:
            return (-int(round(now / self.limits.dt)) - f - 1) % c + 1
        phase = (k - f - 1) % c + 1
        last = f + c * ((h - f) // c - 2)      # the last coarse node, less the phase
        if last + phase < k < h and k - last <= phase_count(st):
            # past the comb, in the last stage: a longer first coarse stage (up to 2c - 1
            # steps) moves the comb's last node onto it
            phase = k - last
        return phase


def is_uniform(settings: OcpSettings) -> bool:
    return settings.coarse_steps <= 1 or settings.fine_steps >= settings.horizon_steps


def grid_steps(settings: OcpSettings, phase: int) -> np.ndarray:
    """The nodes of the problem, in steps of dt from now.

    Uniform (coarse_steps 1, or fine_steps >= the horizon): every step. Otherwise every
    step up to fine_steps F, then a stage of `phase` steps (1..2c - 1, c = coarse_steps),
    then stages of c steps, and a last stage to the horizon H (2c - phase steps when
    c divides H - F). The number of stages, F + (H - F) // c, is the same for every phase,
    so one solver serves them all;
    the phase puts a node on the step that matters (`phase_for`: the arrival), and as that
    step comes one step nearer per call, the phase falls by one and the coarse nodes stay
    where they were in time (a shifted warm start lands on them). (A last stage of 0 to
    c - 1 steps was tried first: its stage of zero length, a duplicated node with its
    following row twice, stalled HPIPM behind a lead, 50 iterations in 4 of 437 calls.)
    """
    h, f, c = settings.horizon_steps, settings.fine_steps, settings.coarse_steps
    if is_uniform(settings):
        return np.arange(h + 1)
    m = (h - f) // c
    coarse = f + phase + c * np.arange(m - 1)
    return np.concatenate([np.arange(f + 1), coarse, [h]]).astype(int)


def phase_count(settings: OcpSettings) -> int:
    """How many phases a grid has (grid_steps): 1 when uniform, else up to the one that
    leaves the last stage one step (2c - 1 when c divides H - F)."""
    if is_uniform(settings):
        return 1
    h, f, c = settings.horizon_steps, settings.fine_steps, settings.coarse_steps
    return max(h - (f + c * ((h - f) // c - 2)) - 1, 1)


def rule_slots(settings: OcpSettings) -> np.ndarray:
    """The following rule's rows per stage, 0..N: the most dt steps the stage spans in any
    phase (1 at node N; all 1 on a uniform grid)."""
    phases = range(1, phase_count(settings) + 1)
    spans = np.max([np.diff(grid_steps(settings, ph)) for ph in phases], axis=0)
    return np.append(spans, 1).astype(int)


def constraint_rows(n: int, slots: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Row indices of the dynamics and of the following rule, in the order CasADi's hpipm
    interface (its N/nx/nu/ng layout) requires: for stage k < N the NX rows of
    x_{k+1} = f(x_k, u_k), then stage k's slots[k] general rows (C x_k + D u_k); stage N's
    rows last (hpipm_interface.cpp's A/B/C/D/I blocks; test_lead_following.py solves a
    problem with active rows against IPOPT). slots None: NG per stage."""
    slots = np.full(n + 1, NG) if slots is None else np.asarray(slots)
    dyn, lead, r = [], [], 0
    for k in range(n + 1):
        if k < n:
            dyn += range(r, r + NX)
            r += NX
        lead += range(r, r + int(slots[k]))
        r += int(slots[k])
    return np.array(dyn), np.array(lead)


def release_loss(a: np.ndarray, up: float, dt: float) -> np.ndarray:
    """Speed lost from applying acceleration a (< 0) now and then raising it by `up` per
    step until 0: dt Σ_{i<m} -(a + i·up), m = ceil(-a / up); 0 for a >= 0."""
    m = np.ceil(np.maximum(-a, 0.0) / up)
    return dt * (-m * a - up * m * (m - 1) / 2)


def release_accel(v: float, up: float, dt: float) -> float:
    """The acceleration a <= 0 whose release (release_loss) loses exactly v."""
    if v <= 0:
        return 0.0
    q = 2 * v / (up * dt)
    m = max(math.ceil((-1 + math.sqrt(1 + 4 * q)) / 2 - 1e-12), 1)
    return -(v / (m * dt) + up * (m - 1) / 2)


def start_state(v: float, a: float, limits: PlannerLimits) -> tuple[float, float]:
    """The start speed and acceleration of the problem: clamped to the limits, and a
    deceleration too strong to be released at j_max in the discrete model before the speed
    falls to STANDSTILL_MARGIN raised to the one that just can (release_accel).

    Near standstill the jerk bound yields to v >= 0: a vehicle braking to a stop (the
    tracker's own stop after the plan's end, a brake held at rest) decelerates harder than
    any jerk-limited release from its speed allows, and the problem with its measured
    deceleration has no solution (HPIPM stops on its minimum step, solver_failed(2)). A
    real vehicle's deceleration jumps to zero as it comes to rest; the plan does the same,
    at its first step. arrival.physical_start caps by the continuous-time bound
    -sqrt(2 j v), which the discrete model's release (it loses up to |a| dt / 2 more)
    does not meet; STANDSTILL_MARGIN keeps the release off v = 0 exactly (a bound active
    at every feasible point, what an interior-point method cannot handle).
    """
    v0 = min(max(v, 0.0), limits.v_max)
    a0 = min(max(a, limits.a_min), limits.a_max)
    if a0 < 0:
        dt = limits.dt
        a0 = max(a0, release_accel(max(v0 - STANDSTILL_MARGIN, 0.0), limits.j_max * dt, dt))
    return v0, a0


class QpBackend:
    """The convex QP with a structure-exploiting CasADi conic solver (default HPIPM).

    Converting a 1400-element numpy vector into a CasADi DM costs ~0.2 ms, more than a
    solver iteration, so the per-call bounds, H and g are computed by a CasADi Function from
    ten numbers (OcpTargets) and the previous solution, which stays a DM throughout; the
    following rule's bounds come in as one vector of N+1.

    Two solvers, both built here, once: the problem without the following rows (no lead:
    exactly the QP of API 2, so free-road plans and their solve times are unchanged) and
    the problem with them (ng = 1 per stage). One solver with the rows always present and
    an inactive bound without a lead was measured first: its free-road solutions moved by
    up to 0.12 m (both within the solver's tolerance, the interior-point path differs) and
    its solve time grew by ~18 % (median), so the rows are only solved for when there is a
    lead. Both solvers share the variable layout: either's solution warm-starts the other.

    With the rows, HPIPM's fast mode (speed_abs) can stall on the hardest lead problems
    (a cut-in: the start far inside the rule, full braking and the relaxed rows nearly
    active together; it stops on its minimum step); such a solve is repeated once by a
    third solver, the same problem in HPIPM's robust mode (built here too), which is
    ~1.7x slower per call and so is not the default. The caller may ask for the robust
    one first (`robust_first`): the optimization planner does on a cold start (no shifted
    warm start) from a state that already breaks the rule, where the fast mode stalled in
    the cut-ins tried; there the fast one is the retry.
    """

    def __init__(self, problem: ArrivalProblem):
        # The fast mode goes first with the rows on every grid (the robust one where the caller
        # asks, and on a stall). On the default 10 / 5 grid behind the benchmark's leads the
        # fast mode took 7 (queue) and 8 (cut-in) iterations in the median against the robust
        # mode's 9 and 9, with one stall retried in each (3 alternating pairs of runs: median
        # 0.86-1.10 / 0.90-1.32 ms against 1.22-1.38 / 1.17-1.29; p99 1.26-1.89 / 1.19-2.69
        # against 1.73-2.39 / 1.52-1.99; a script around eco-bench planner's lead closed loops,
        # bench.closed_loop, with the order set by hand in the tree for each: no switch keeps
        # the other order, so no project command repeats it). Robust first had been chosen on a
        # 30 / 5 grid before the constant jerk and the rows on every dt step, where the fast
        # mode stalled in 9 of 631 cut-in calls.
        self.p = problem
        self.solver = _conic(problem, problem.A, 0, 'eco_arrival_qp')
        self.solver_lead = _conic(problem, problem.A_lead, NG, 'eco_arrival_qp_lead')
        self.solver_lead_retry = (_conic(problem, problem.A_lead, NG, 'eco_arrival_qp_lead_r',
                                         mode='robust')
                                  if problem.settings.qp_solver == 'hpipm' else None)
        self._inputs = _input_function(problem)
        self._inputs_lead = _solver_input_function(problem)
        self._check = _check_function(problem, problem.A)
        self._check_lead = _check_function(problem, problem.A_lead)
        # the one-step shift of a uniform grid (a coarse grid's are the problem's:
        # ArrivalProblem.shifted_dm)
        self._shift_one = _shift_function(problem) if problem.uniform else None

    def shift_one(self, x: ca.DM) -> ca.DM:
        return self._shift_one(x)

    def solve(self, targets: OcpTargets, warm, lead_ub: np.ndarray | None = None,
              robust_first: bool = False, rows_first: bool = True,
              retry: bool = True) -> OcpSolution:
        """Solve; `warm` is a DM (kept from the last call) or a numpy vector or None;
        `lead_ub` the following rule's bound per stage (ArrivalProblem.lead_bounds) or
        None (no lead).

        With a lead and rows_first=False the problem is first solved without the rows:
        if that solution keeps every row (to VIOLATION_TOL) it is the solution with them
        too (a minimum over a larger set that lies in the smaller one), and it is
        returned (`rows` 'inactive'); otherwise the rows are solved for ('active'). The
        caller guesses (the optimization planner: from the last call's slack).
        robust_first: the robust solver first and the fast one as the retry (the
        caller's guess that the fast one would stall); retry=False: no retry."""
        p = self.p
        if warm is None:
            warm = ca.DM.zeros(p.nv)
        elif not isinstance(warm, ca.DM):
            warm = ca.DM(np.asarray(warm, dtype=float))
        t0 = time.perf_counter()
        tv = _target_vector(targets, p)
        rows = ''
        if lead_ub is None or not rows_first:
            H, g, lbx, ubx, x0 = self._inputs(tv, warm)
            res = self.solver(h=H, g=g, a=p.A, lbx=lbx, ubx=ubx, lba=0.0, uba=0.0, x0=x0)
            stats = self.solver.stats()
            status = str(stats.get('return_status', ''))
            iters = int(stats.get('iter_count', -1) or -1)
            if lead_ub is not None:
                x_dm = res['x']
                x = x_dm.full().ravel()
                if stats.get('success', False) and p.rule_excess(x, lead_ub) <= VIOLATION_TOL:
                    rows = 'inactive'
                else:
                    res = None
            if lead_ub is None or res is not None:
                return self._package(res, stats, status, iters, t0,
                                     self._check(res['x'], lbx, ubx, 0.0, 0.0), rows)
            status, iters = f'{status}:rows_active->', iters
        else:
            status, iters = '', 0
        rows = 'active'
        first, second = self.solver_lead, self.solver_lead_retry
        if robust_first and second is not None:
            first, second = second, first
        H, g, lbx, ubx, x0, lba, uba = self._inputs_lead(tv, warm, ca.DM(lead_ub))
        res = first(h=H, g=g, a=p.A_lead, lbx=lbx, ubx=ubx, lba=lba, uba=uba, x0=x0)
        stats = first.stats()
        status += str(stats.get('return_status', ''))
        iters += int(stats.get('iter_count', -1) or -1)
        # the other mode also when the first stopped on its iteration cap: a stall, not an
        # infeasible arrival (measured on a 30 / 5 grid behind the benchmark's queue:
        # the fast mode's cap in 1 of 437 calls, the robust one from the same start: 8)
        stalled = str(stats.get('return_status', '')) == HPIPM_MAX_ITER
        if not stats.get('success', False) and (retry or stalled) and second is not None:
            res = second(h=H, g=g, a=p.A_lead, lbx=lbx, ubx=ubx, lba=lba, uba=uba, x0=x0)
            stats = second.stats()
            kind = 'fast' if robust_first else 'robust'
            status = f'{status}->{kind}:{stats.get("return_status", "")}'
            iters += int(stats.get('iter_count', -1) or -1)
        return self._package(res, stats, status, iters, t0,
                             self._check_lead(res['x'], lbx, ubx, lba, uba), rows)

    def _package(self, res, stats, status, iters, t0, violation, rows) -> OcpSolution:
        solve_ms = (time.perf_counter() - t0) * 1e3
        x_dm = res['x']
        x = np.fromiter(x_dm.nonzeros(), float, self.p.nv)   # a third of .full()'s time
        sol = _solution(self.p, x, None, None, bool(stats.get('success', False)), status,
                        solve_ms, iters, violation=float(violation))
        sol.dm = x_dm
        sol.rows = rows
        return sol


# The grid phases of a problem share the sparsity of H and A (their values are call
# inputs), so they share the solvers: one per (settings, rows, mode), built once.
_CONICS: dict[tuple, ca.Function] = {}


def _conic(problem: ArrivalProblem, A: ca.DM, ng: int, name: str,
           mode: str = 'speed_abs') -> ca.Function:
    key = (problem.settings, ng, mode, name)
    solver = _CONICS.get(key)
    if solver is None:
        solver = _CONICS[key] = _build_conic(problem, A, ng, name, mode)
    return solver


def _build_conic(problem: ArrivalProblem, A: ca.DM, ng: int, name: str,
                 mode: str) -> ca.Function:
    st = problem.settings
    opts: dict = {'error_on_fail': False}
    if st.qp_solver == 'hpipm':
        n = problem.N
        ng_list = problem.row_slots.tolist() if ng else [0] * (n + 1)
        opts.update({'N': n, 'nx': [NX] * (n + 1), 'nu': [NU] * n + [0], 'ng': ng_list,
                     'hpipm': {'mode': mode, 'iter_max': st.iter_max,
                               'res_g_max': st.tol, 'res_b_max': st.tol,
                               'res_d_max': st.tol, 'res_m_max': st.tol,
                               'warm_start': 1}})
        if st.mu0 > 0:
            opts['hpipm']['mu0'] = st.mu0
    elif st.qp_solver == 'osqp':
        opts.update({'osqp': {'verbose': False, 'eps_abs': st.tol, 'eps_rel': st.tol,
                              'max_iter': 100 * st.iter_max, 'polish': False},
                     'warm_start_primal': True})
    return ca.conic(name, st.qp_solver, {'h': problem.H_sparsity, 'a': A.sparsity()}, opts)


# Building the conic solvers and their input functions takes ~100 ms, as long as 30 solves; a
# lockstep sweep configures a planner per run, mostly with the same problem. A solver is a
# pure function of its inputs (each call gets its bounds, weights and warm start), so runs
# share one per (limits, fuel model, settings); test_sweep.py checks that a run's row does
# not depend on the runs before it in the process.
_QP_BACKENDS: dict[tuple, QpBackend] = {}


_PROBLEMS: dict[tuple, dict[int, ArrivalProblem]] = {}


def arrival_problems(limits: PlannerLimits, fuel: FuelModel, settings: OcpSettings
                     ) -> dict[int, ArrivalProblem]:
    """The problem of each grid phase, with their shifts prepared, built once per process
    (as the solvers: a lockstep run configures its planner, and building the phases of a
    coarse grid took 0.18 s of a 1.5 s run). A problem is read-only after this."""
    key = (limits, fuel, settings)
    problems = _PROBLEMS.get(key)
    if problems is None:
        problems = {k: ArrivalProblem(limits, fuel, settings, k)
                    for k in range(1, phase_count(settings) + 1)}
        if len(problems) > 1:
            for problem in problems.values():
                problem.prepare_shifts(problems.values())
        _PROBLEMS[key] = problems
    return problems


def qp_backend(problem: ArrivalProblem) -> QpBackend:
    """The QpBackend of this problem, built once per process."""
    key = (problem.limits, problem.fuel, problem.settings, problem.phase)
    backend = _QP_BACKENDS.get(key)
    if backend is None:
        backend = _QP_BACKENDS[key] = QpBackend(problem)
    return backend


def _target_vector(t: OcpTargets, p: ArrivalProblem) -> list[float]:
    """The ten numbers of a call, with its steps as node indices (ArrivalProblem.nodes)."""
    lim = p.limits
    k_arr, k_dep, k_track, k_clear = p.nodes(t)
    return [t.s0, *start_state(t.v0, t.a0, lim),
            float(k_arr), max(t.v_arrival_lo, 0.0), min(t.v_arrival_hi, lim.v_max),
            float(k_dep), float(k_track),
            float(k_clear) if k_clear is not None else 1e9,
            lim.stop_line if t.s_arrival is None else float(t.s_arrival)]


def _input_function(p: ArrivalProblem) -> ca.Function:
    """(targets[10], warm start) -> (H, g, lbx, ubx, clipped warm start), the numpy
    ArrivalProblem.bounds / h_g written as one CasADi expression graph."""
    par, warm, _, out = _input_expressions(p)
    fn = ca.Function('eco_arrival_inputs', [par, warm], out[:5])
    return fn.expand()  # SX evaluation of these elementwise ops is several times faster


def _solver_input_function(p: ArrivalProblem) -> ca.Function:
    """(targets[10], warm start, lead bound[N+1]) -> (H, g, lbx, ubx, warm start, lba,
    uba): _input_function's graph plus the constraint rows' bounds (row_bounds)."""
    par, warm, lead, out = _input_expressions(p)
    fn = ca.Function('eco_arrival_solver_inputs', [par, warm, lead], out)
    return fn.expand()


def _input_expressions(p: ArrivalProblem):
    lim, st = p.limits, p.settings
    idx = np.arange(p.nv)
    stage = ca.DM(idx // STAGE)
    comp = idx % STAGE
    is_s, is_v, is_a, is_j = (ca.DM((comp == c).astype(float)) for c in range(STAGE))
    par = ca.MX.sym('targets', N_TARGETS)
    warm = ca.MX.sym('warm', p.nv)
    lead = ca.MX.sym('lead_ub', p.steps + 1)   # the rule's bound on the dt grid
    (s0, v0, a0, k_arr, v_lo, v_hi, k_dep, k_track, k_clear,
     s_arr) = (par[i] for i in range(N_TARGETS))
    tracking = stage >= k_track
    at_arrival = (stage == k_arr) * (k_arr > 0)
    if p.uniform:
        # one-step stages: the speed tracking is a diagonal term at each node
        w = ca.DM(p.node_dt[idx // STAGE]) * st.w_speed * tracking * is_v
        h = (ca.DM(p.h_fuel) + 2 * w) * st.cost_scale
        g = (ca.DM(p.g_fuel) - 2 * w * lim.v_exp
             - st.w_arrival_speed * at_arrival * is_v) * st.cost_scale
        hessian = ca.diag(h)
    else:
        # the coarse grid's objective (ArrivalProblem._coarse_objective): the tracking's
        # blocks from its first node on
        h = (ca.DM(p.h_fuel) + tracking * ca.DM(p.h_track)) * st.cost_scale
        g = (ca.DM(p.g_fuel) + tracking * ca.DM(p.g_track) * lim.v_exp
             - st.w_arrival_speed * at_arrival * is_v) * st.cost_scale
        hessian = ca.diag(h)
        off = (ca.DM(p.off_fuel) + (ca.DM(p.off_stage) >= k_track) * ca.DM(p.off_track)) \
            * st.cost_scale
        order = p._off_order
        pick = ca.DM(ca.Sparsity.triplet(len(order), len(p.off_fuel), list(range(len(order))),
                                         order.tolist()), 1.0)
        hessian = hessian + ca.MX(p._off_sparsity, ca.mtimes(pick, off))
    far = p.far(s0)
    k_hold = ca.fmin(ca.fmax(k_dep, 0), p.N + 1)
    ub_s = ca.if_else(stage < k_hold, ca.fmax(lim.stop_line, s0), far)
    lb_s = ca.if_else(stage >= ca.fmax(k_clear, 1), lim.stop_line + CLEAR_MARGIN, s0 - 1e-3)
    lb = is_s * lb_s + is_a * lim.a_min + is_j * lim.j_min
    ub = is_s * ub_s + is_v * lim.v_max + is_a * lim.a_max + is_j * lim.j_max
    lb = ca.if_else(at_arrival * is_s, s_arr, lb)
    ub = ca.if_else(at_arrival * is_s, s_arr, ub)
    lb = ca.if_else(at_arrival * is_v, v_lo, lb)
    ub = ca.if_else(at_arrival * is_v, v_hi, ub)
    first = ca.DM((idx < NX).astype(float))
    x0 = ca.vertcat(s0, v0, a0, ca.DM.zeros(p.nv - NX))
    lb = ca.if_else(first, x0, lb)
    ub = ca.if_else(first, x0, ub)
    # the constraint rows: dynamics = 0, the following rule in
    # [s0 - LEAD_ROW_FLOOR, min(lead, free)]
    rows = np.zeros(p.na)
    rows[p.lead_rows] = 1.0
    active = p.row_step >= 0
    pick = ca.DM(ca.Sparsity.triplet(p.na, p.steps + 1, p.lead_rows[active].tolist(),
                                     p.row_step[active].tolist()), 1.0)
    inactive = np.zeros(p.na)
    inactive[p.lead_rows[~active]] = 1.0
    free = far + FOLLOW_TIME_GAP_S * lim.v_max
    uba = ca.mtimes(pick, ca.fmin(lead, free)) + ca.DM(inactive) * free
    lba = ca.DM(rows) * (s0 - LEAD_ROW_FLOOR)
    out = [hessian, g, lb, ub, ca.fmin(ca.fmax(warm, lb), ub), lba, uba]
    return par, warm, lead, out


def _check_function(p: ArrivalProblem, A: ca.DM) -> ca.Function:
    """(x, lbx, ubx, lba, uba) -> the largest bound or row violation of x (>= 0), the
    check ArrivalProblem.violation makes, on the solver's own inputs and in CasADi: a
    result is judged without converting the bounds to numpy (~25 µs each)."""
    x, lbx, ubx = (ca.MX.sym(n, p.nv) for n in ('x', 'lbx', 'ubx'))
    lba, uba = (ca.MX.sym(n, A.size1()) for n in ('lba', 'uba'))
    ax = ca.mtimes(A, x)
    worst = ca.fmax(ca.mmax(ca.fmax(lbx - x, x - ubx)), ca.mmax(ca.fmax(lba - ax, ax - uba)))
    return ca.Function('eco_arrival_check', [x, lbx, ubx, lba, uba],
                       [ca.fmax(worst, 0.0)]).expand()


def _shift_function(p: ArrivalProblem, old: ArrivalProblem | None = None) -> ca.Function:
    """Warm start one step later (ArrivalProblem.shift) from a solution on `old`'s grid
    (default p's), as one sparse product: an expanded Function evaluates it on a DM in
    a quarter of the time of a DM product."""
    old = p if old is None else old
    x = ca.MX.sym('x', old.nv)
    return ca.Function('eco_arrival_shift', [x], [ca.mtimes(shift_matrix(p, old, 1), x)]
                       ).expand()


def shift_matrix(new: ArrivalProblem, old: ArrivalProblem, steps: int) -> ca.DM:
    """ArrivalProblem.shift(x, steps, old) as a sparse matrix (its exact zeros left out, so
    that on a uniform grid the product is the drop-and-repeat, bit for bit)."""
    k, tau = new.shift_source(steps, old)
    moves = motion(tau, old._held(k))
    rows, cols, vals = [], [], []
    for i, kk in enumerate(k.tolist()):
        r, c = i * STAGE, kk * STAGE
        entries = [(r + a, c + b, float(moves[i, a, b])) for a in range(NX)
                   for b in range(STAGE) if b < NX or kk < old.N]
        if i < new.N and kk < old.N:
            entries.append((r + 3, c + 3, 1.0))   # the jerk of the stage it lies in
        for rr, cc, vv in entries:
            if vv != 0.0:
                rows.append(rr)
                cols.append(cc)
                vals.append(vv)
    sp = ca.Sparsity.triplet(new.nv, old.nv, rows, cols)
    order = np.lexsort((np.array(rows), np.array(cols)))
    return ca.DM(sp, np.array(vals)[order])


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
        j = x[problem.i_j.tolist()]
        # the dt grid's v and a (on a uniform grid: the nodes'), the fuel in its original
        # form; per node w = w_speed dt_k from the tracking's first node (speed_weights),
        # on the dt grid the weight of each step's stage, and the last node's own term
        m_v, m_a = problem.sample_maps()
        v_dt = ca.mtimes(ca.DM(ca.sparsify(ca.DM(m_v))), x)
        a_dt = ca.mtimes(ca.DM(ca.sparsify(ca.DM(m_a))), x)
        fuel = lim.dt * ca.sum1(f.alpha + f.beta * v_dt + f.gamma * v_dt ** 2
                                + f.theta * v_dt * a_dt + f.eta * a_dt ** 2)
        stage_of_step = problem._out_node[:-1]
        per_step = ca.DM(ca.Sparsity.triplet(problem.steps, problem.N,
                                             list(range(problem.steps)),
                                             stage_of_step.tolist()), 1.0)
        w_dt = st.w_speed * lim.dt * ca.mtimes(per_step, w[:-1] > 0)
        track = ca.sum1(w_dt * (v_dt - lim.v_exp) ** 2) + w[-1] * (v[-1] - lim.v_exp) ** 2
        reward = st.w_arrival_speed * ca.dot(sel, v)
        cost = st.cost_scale * (fuel + track + st.w_jerk * ca.sumsqr(j) - reward)
        opts = {'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
                'ipopt.tol': tol, 'ipopt.max_iter': max_iter, 'error_on_fail': False,
                'ipopt.hessian_constant': 'yes', 'ipopt.jac_c_constant': 'yes',
                'ipopt.jac_d_constant': 'yes', 'ipopt.warm_start_init_point': 'yes'}
        # as the QP backend: without the following rows when there is no lead
        self.solver, self.solver_lead = (
            ca.nlpsol(name, 'ipopt', {'x': x, 'p': ca.vertcat(w, sel), 'f': cost,
                                      'g': ca.mtimes(ca.MX(A), x)}, opts)
            for name, A in (('eco_arrival_nlp', problem.A),
                            ('eco_arrival_nlp_lead', problem.A_lead)))
        self._lam = None

    def solve(self, targets: OcpTargets, warm: np.ndarray | None,
              lead_ub: np.ndarray | None = None) -> OcpSolution:
        p = self.p
        lb, ub = p.bounds(targets)
        solver = self.solver
        lbg = ubg = 0.0
        if lead_ub is not None:
            solver = self.solver_lead
            lbg, ubg = p.row_bounds(targets, lead_ub)
        sel = np.zeros(p.N + 1)
        k_arr = p.nodes(targets)[0]
        if k_arr > 0:
            sel[k_arr] = 1.0
        args = dict(p=np.concatenate([p.speed_weights(p.nodes(targets)[2]), sel]),
                    lbx=lb, ubx=ub, lbg=lbg, ubg=ubg,
                    x0=np.clip(warm, lb, ub) if warm is not None else (lb + ub) / 2)
        t0 = time.perf_counter()
        res = solver(**args)
        solve_ms = (time.perf_counter() - t0) * 1e3
        stats = solver.stats()
        x = np.asarray(res['x']).ravel()
        return _solution(p, x, lb, ub, bool(stats.get('success', False)),
                         str(stats.get('return_status', '')), solve_ms,
                         int(stats.get('iter_count', -1)), targets, lead_ub)


def _solution(p: ArrivalProblem, x, lb, ub, success, status, solve_ms, iters,
              targets: OcpTargets | None = None, lead_ub: np.ndarray | None = None,
              violation: float | None = None) -> OcpSolution:
    """Package a solver result; a non-finite or constraint-violating one is a failure.
    `violation`: the result's, judged already (QpBackend: against what the solver was
    given, _check_function); else judged here by ArrivalProblem.violation."""
    if violation is None and success and np.all(np.isfinite(x)):
        if lb is None:
            lb, ub = p.bounds(targets)
        violation = p.violation(x, lb, ub, lead_ub)
    if not np.all(np.isfinite(x)):
        success, status = False, status + ':non_finite'
    elif success and violation > VIOLATION_TOL:
        success, status = False, status + ':constraint_violation'
    s, v, a, j = p.split(x)
    return OcpSolution(success, status, solve_ms, iters, s.copy(), v.copy(), a.copy(),
                       j.copy(), x)


def arrival_step(t_arrival: float, now: float, dt: float) -> int:
    """Grid step of an arrival: rounded up, so that the crossing is never early."""
    return int(math.ceil((t_arrival - now) / dt - 1e-6))
