"""Planner replan-time benchmark (`eco-bench planner`, eco_bringup's front door).

    eco-bench planner [--seed-every 10] [--fuel-every 25] [--no-ipopt] [--paced-states 300]
                      [--paced-period-ms 100] [--breakdown]
                      [--seed-path ../shared/anchors/seed_style_planner.py]
    python -m eco_planner_pkg.bench planner [the same options]

`planner` drives the reference experiment (s = 0 at 5 m/s, red 34.8 s from t0) with
perfect tracking, replanning every 0.1 s until the vehicle passes exit_s, for every plugin,
and times each replan. In the same process and over the same replanning states it times
the built-once IPOPT variant of the same problem and the seed-style baseline
(../shared/anchors/seed_style_planner.py, which rebuilds its IPOPT problem on every call;
it is timed on every k-th state because one call takes ~0.1 to 1 s). It then compares the
fuel of the optimization plans with a tightly converged IPOPT solve (tol 1e-8) of the same
inputs, and prints a markdown table.

In the same process it drives the same experiment behind a vehicle ahead (`BenchLead`,
API 3 plugins get it): a lead 30 m ahead at the approach speed that stops at the red line
and leaves after the green, and a cut-in 5 m ahead (closer than the following rule), and
prints the optimization QP's replan time with the lead beside the one without (the
acceptance: p99 within 1.5x), the closest gap and the worst excess over the rule.

Paced: the reference states replayed into the default planner and today's at the node's
pace (one call per replan period, sleeping between): on this host that alone makes a
replan ~3x slower than back to back (cold caches), which is most of the node's figure.
`--breakdown` times the default planner's replan part by part (BREAKDOWN_PARTS), back to
back and at that pace, over the same states: where the paced call's extra time goes.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import importlib.util
import inspect
import math
import os
import pathlib
import platform
import sys
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field

import numpy as np
from eco_common.bench_figures import Headline, Stat
from eco_common.crossing import crossing_time
from eco_common.lead import (
    DEFAULT_LENGTH_M,
    FOLLOW_MIN_GAP_M,
    FOLLOW_TIME_GAP_S,
    LeadPrediction,
    predict,
)
from eco_common.trajectory import EgoState

from eco_planner_pkg import arrival as arr
from eco_planner_pkg import ocp
from eco_planner_pkg.ocp import IpoptBackend
from eco_planner_pkg.plugin_api import PlannerLimits, SignalView, takes_lead
from eco_planner_pkg.plugins import optimization
from eco_planner_pkg.plugins.optimization import targets_for
from eco_planner_pkg.registry import load_planner
from eco_planner_pkg.scenarios import reference_spat

_SEED_RELATIVE = pathlib.Path('..') / 'shared' / 'anchors' / 'seed_style_planner.py'


def default_seed_path() -> pathlib.Path:
    """../shared/anchors/seed_style_planner.py beside the workspace this module is in (a
    symlinked colcon install resolves to src/), else beside the working directory."""
    here = pathlib.Path(__file__).resolve()
    for parent in here.parents:
        if (parent / 'src' / 'eco_planner_pkg').is_dir():
            candidate = parent / _SEED_RELATIVE
            if candidate.exists():
                return candidate.resolve()
    return _SEED_RELATIVE


@dataclass
class Timing:
    """Wall-clock and CPU (thread) time per call, in ms."""
    label: str
    ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    fallbacks: int = 0
    note: str = ''
    min_gap: float = float('nan')      # m, behind a lead: the closest gap (true lead)
    rule_excess: float = float('nan')  # m, the largest s + h v - (lead - d0) (> 0: closer)
    causes: Counter = field(default_factory=Counter)   # fallback statuses, counted
    reports: list = field(default_factory=list)   # the lead report of each call (or None)

    def add(self, wall_s: float, cpu_s: float):
        self.ms.append(wall_s * 1e3)
        self.cpu_ms.append(cpu_s * 1e3)

    @property
    def cpu_median(self) -> float:
        return float(np.median(self.cpu_ms)) if self.cpu_ms else float('nan')

    @property
    def cpu_p99(self) -> float:
        return float(np.percentile(self.cpu_ms, 99)) if self.cpu_ms else float('nan')

    @property
    def median(self) -> float:
        return float(np.median(self.ms)) if self.ms else float('nan')

    @property
    def p99(self) -> float:
        return float(np.percentile(self.ms, 99)) if self.ms else float('nan')


def load_seed(path: pathlib.Path):
    spec = importlib.util.spec_from_file_location('seed_style_planner', path)
    if spec is None or spec.loader is None:
        raise FileNotFoundError(path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@dataclass(frozen=True)
class BenchLead:
    """The benchmark's vehicle ahead, scripted, and reported as a perception stack would:
    its state with eco_common.lead.predict's constant-acceleration prediction.

    'queue': its rear `gap_m` ahead of the ego's start at `speed` (the approach speed); it
    brakes at `decel` to stand with its front `stop_short_m` before the stop line, and
    leaves arrival.QUEUE_START_DELAY_S after the green at arrival.QUEUE_DISCHARGE_ACCEL
    to v_exp (the discharge the planners assume, so their estimate is the script's).
    'cut_in': appears at `appear_s`, `gap_m` ahead of the ego's front at the ego's speed
    less `slower`, and keeps that speed (it reaches the line on the green).
    """
    kind: str = 'queue'
    gap_m: float = 30.0
    speed: float = 5.0
    decel: float = 1.0
    stop_short_m: float = 0.5
    appear_s: float = 8.0
    slower: float = 1.0
    length: float = DEFAULT_LENGTH_M

    def label(self) -> str:
        if self.kind == 'queue':
            return (f'lead {self.gap_m:g} m ahead at {self.speed:g} m/s, stops at the red '
                    'line')
        return f'cut-in {self.gap_m:g} m ahead at {self.appear_s:g} s, {self.slower:g} m/s slower'


class LeadScript:
    """One run of a BenchLead: `at(now, ego)` is the report (None: no lead yet), `true`
    the script's own state (the judge's)."""

    def __init__(self, lead: BenchLead, view: SignalView, limits: PlannerLimits):
        self.lead, self.limits = lead, limits
        self._cut: tuple[float, float, float] | None = None   # t, s, v when it appears
        if lead.kind == 'queue':
            self.s_stop = limits.stop_line - lead.length - lead.stop_short_m
            brake = lead.speed ** 2 / (2 * lead.decel)
            self.t_brake = (self.s_stop - brake - lead.gap_m) / lead.speed
            window = view.first_window(self.t_brake)
            self.t_go = (window.start if window is not None else math.inf) \
                + arr.QUEUE_START_DELAY_S

    def true(self, now: float) -> tuple[float, float, float] | None:
        """(s, v, a) of the lead's rear at `now`, None while there is none."""
        c = self.lead
        if c.kind == 'cut_in':
            if self._cut is None or now < self._cut[0]:
                return None
            t0, s0, v = self._cut
            return s0 + v * (now - t0), v, 0.0
        if now < self.t_brake:
            return c.gap_m + c.speed * now, c.speed, 0.0
        tau = now - self.t_brake
        t_stop = c.speed / c.decel
        if tau < t_stop:
            return (c.gap_m + c.speed * self.t_brake + c.speed * tau - c.decel * tau * tau / 2,
                    c.speed - c.decel * tau, -c.decel)
        if now < self.t_go:
            return self.s_stop, 0.0, 0.0
        go = now - self.t_go
        accel = arr.QUEUE_DISCHARGE_ACCEL
        ramp = min(go, self.limits.v_exp / accel)
        return (self.s_stop + accel * ramp * ramp / 2 + self.limits.v_exp * (go - ramp),
                accel * ramp, accel if go < ramp + 1e-12 else 0.0)

    def at(self, now: float, ego: EgoState) -> LeadPrediction | None:
        c = self.lead
        if c.kind == 'cut_in' and self._cut is None and now >= c.appear_s:
            self._cut = (now, ego.s + c.gap_m, max(ego.v - c.slower, 0.0))
        state = self.true(now)
        if state is None:
            return None
        return predict(*state, c.length, now, source='bench')


# the runs behind a vehicle ahead (after the free-road ones, in the same process)
LEAD_VARIANTS = (
    ('optimization', {'qp_solver': 'hpipm'}, BenchLead()),
    ('optimization', {'qp_solver': 'hpipm'}, BenchLead('cut_in', gap_m=5.0)),
    ('analytical', {}, BenchLead()),
)


def closed_loop(plugin_name: str, params: dict, view: SignalView, limits: PlannerLimits,
                max_cycles: int = 2000, lead: BenchLead | None = None):
    """Replan every dt from the reference entry state with perfect tracking.

    Returns the timing and the list of (now, ego) replanning states. With `lead`, an API 3
    plugin is told of it (as the planner cycle does) and the timing records the closest gap
    and the largest excess over the following rule, judged against the true lead.
    """
    planner = load_planner(plugin_name, params)
    ego = EgoState(0.0, 5.0, 0.0, 0.0)
    timing = Timing(plugin_name if not params.get('qp_solver') else
                    f'{plugin_name} ({params["qp_solver"]})')
    script = LeadScript(lead, view, limits) if lead is not None else None
    tell = script is not None and takes_lead(planner)
    states = []
    for c in range(max_cycles):
        now = round(c * limits.dt, 9)
        states.append((now, ego))
        extra = {}
        if script is not None:
            report = script.at(now, ego)
            truth = script.true(now)
            if truth is not None:
                gap = truth[0] - ego.s
                timing.min_gap = np.nanmin([timing.min_gap, gap])
                excess = ego.s + FOLLOW_TIME_GAP_S * ego.v - (truth[0] - FOLLOW_MIN_GAP_M)
                timing.rule_excess = np.nanmax([timing.rule_excess, excess])
            if tell:
                extra = {'lead': report}
        timing.reports.append(extra.get('lead'))
        t0, c0 = time.perf_counter(), time.thread_time()
        traj = planner.plan(ego, view, now, **extra)
        timing.add(time.perf_counter() - t0, time.thread_time() - c0)
        if traj.meta.get('fallback'):
            timing.fallbacks += 1
            timing.causes[str(traj.meta.get('status', ''))] += 1
        ego = traj.sample(now + limits.dt)
        if ego.s >= limits.exit_s:
            break
    return timing, states, planner


# Today's problem (before issue 26): the uniform grid of 360 steps of dt. Its row is timed
# in the same run, and the default's plans are compared with its plans state by state.
TODAY = {'qp_solver': 'hpipm', 'fine_steps': 360, 'coarse_steps': 1}
TODAY_LABEL = "optimization, today's QP (uniform N = 360)"


@dataclass
class Agreement:
    """How the default optimization plans agree with today's on the same states."""
    label: str
    calls: int = 0
    fuel_rel: list[float] = field(default_factory=list)    # |fuel - today's| / today's
    arrival_s: list[float] = field(default_factory=list)   # |t_arrival - today's|
    lost: int = 0        # calls today's solves and the default does not (a fallback)
    arrival_lost: int = 0  # a planned crossing today's has and the default has not

    @property
    def worst_fuel(self) -> float:
        return max(self.fuel_rel, default=0.0)

    @property
    def worst_arrival(self) -> float:
        return max(self.arrival_s, default=0.0)


def agreement(label: str, params: dict, states, reports, view) -> Agreement:
    """Replay the replanning states (and lead reports) of a closed loop into today's
    planner and the default one, each with its own warm starts, and compare their plans
    call by call: the planned fuel over the horizon (meta fuel), the planned crossing."""
    today = load_planner('optimization', dict(params, **TODAY))
    new = load_planner('optimization', params)
    out = Agreement(label)
    for (now, ego), report in zip(states, reports, strict=True):
        extra = {} if report is None else {'lead': report}
        a = today.plan(ego, view, now, **extra).meta
        b = new.plan(ego, view, now, **extra).meta
        out.calls += 1
        if a.get('fallback'):
            continue
        if b.get('fallback'):
            out.lost += 1
            continue
        out.fuel_rel.append(abs(b['fuel'] - a['fuel']) / abs(a['fuel']))
        if a.get('t_arrival') is not None:
            if b.get('t_arrival') is None:
                out.arrival_lost += 1
            else:
                out.arrival_s.append(abs(b['t_arrival'] - a['t_arrival']))
    return out


def time_paced(label: str, params: dict, states, view, period_s: float, count: int
               ) -> Timing:
    """Replay the first `count` replanning states of a closed loop into a fresh planner at
    the node's pace: one call every period_s (the node's timer), sleeping between calls.
    Back to back, a replan finds its code and data in the caches; at 10 Hz on this host
    it does not (the node's case), and the same calls take ~3x longer
    (docs/BENCHMARKS.md, "A faster planner (issue 26)")."""
    planner = load_planner('optimization', params)
    timing = Timing(label, note=f'{count} states, one call every {period_s * 1e3:g} ms')
    due = time.perf_counter()
    for now, ego in states[:count]:
        due += period_s
        time.sleep(max(due - time.perf_counter(), 0.0))
        t0, c0 = time.perf_counter(), time.thread_time()
        traj = planner.plan(ego, view, now)
        timing.add(time.perf_counter() - t0, time.thread_time() - c0)
        if traj.meta.get('fallback'):
            timing.fallbacks += 1
            timing.causes[str(traj.meta.get('status', ''))] += 1
    return timing


# The parts of an optimization replan `--breakdown` times: (owner, attribute, label). The
# solver's own time is HPIPM's t_wall_solver (read where QpBackend packages its result).
HPIPM_OWN = 'of which the solver itself (HPIPM t_wall_solver)'
QP_CALL = 'QP call: inputs, solver, check, packaging (QpBackend.solve)'  # holds HPIPM_OWN
BREAKDOWN_PARTS = (
    (arr, 'plan_arrival', 'arrival decision (arrival.plan_arrival)'),
    (optimization, 'targets_for', 'targets (targets_for)'),
    (optimization.OptimizationPlanner, '_warm_start', 'warm start, the shift (_warm_start)'),
    (ocp.QpBackend, 'solve', QP_CALL),
    (ocp.ArrivalProblem, 'on_dt_grid', 'solution on the dt grid (on_dt_grid)'),
    (ocp.ArrivalProblem, 'planned_fuel', 'planned fuel (planned_fuel)'),
    (optimization, '_crossing', 'crossing time and speed (_crossing)'),
    (optimization.Trajectory, 'from_arrays', 'the Trajectory (Trajectory.from_arrays)'),
)


def _timed(function, into: list):
    @functools.wraps(function)
    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            into.append((time.perf_counter() - t0) * 1e6)
    return timed


@contextlib.contextmanager
def part_timers():
    """While inside, each BREAKDOWN_PARTS call is timed: yields {label: [µs per call]}, with
    HPIPM_OWN from the solver's statistics. The originals are back on exit."""
    times: dict[str, list[float]] = defaultdict(list)
    saved = []

    def package(original):
        @functools.wraps(original)
        def packaged(self, res, stats, *args, **kwargs):
            times[HPIPM_OWN].append(float(stats.get('t_wall_solver', math.nan)) * 1e6)
            return original(self, res, stats, *args, **kwargs)
        return packaged

    wraps = [(owner, attr, lambda f, label=label: _timed(f, times[label]))
             for owner, attr, label in BREAKDOWN_PARTS]
    wraps.append((ocp.QpBackend, '_package', package))
    try:
        for owner, attr, wrap in wraps:
            raw = inspect.getattr_static(owner, attr)
            saved.append((owner, attr, raw))
            kind = type(raw) if isinstance(raw, (classmethod, staticmethod)) else None
            setattr(owner, attr, kind(wrap(raw.__func__)) if kind else wrap(raw))
        yield times
    finally:
        for owner, attr, raw in reversed(saved):
            setattr(owner, attr, raw)


def breakdown(states, view, period_s: float, count: int
              ) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """The default planner's parts (part_timers) over the first `count` reference states,
    back to back and then paced at period_s, each into a fresh planner; the whole plan()
    call is the row 'plan()'."""
    out = []
    for period in (0.0, period_s):
        with part_timers() as times:
            timing = time_paced('breakdown', {'qp_solver': 'hpipm'}, states, view, period,
                                count)
        times['plan()'] = [ms * 1e3 for ms in timing.ms]
        out.append(times)
    return out[0], out[1]


def print_breakdown(hot: dict, cold: dict, period_ms: float) -> None:
    labels = ['plan()', *(label for _o, _a, label in BREAKDOWN_PARTS)]
    labels.insert(labels.index(QP_CALL) + 1, HPIPM_OWN)
    print(f'\nThe default planner\'s replan by part, median µs per call (the parts wrapped by '
          f'a timer; {len(hot.get("plan()", []))} states back to back, then one call every '
          f'{period_ms:g} ms):\n')
    print('| part | calls | back to back | paced | paced / back to back |')
    print('|---|---|---|---|---|')
    parts_hot = parts_cold = 0.0
    for label in labels:
        if not hot.get(label) or not cold.get(label):
            continue
        h, c = float(np.median(hot[label])), float(np.median(cold[label]))
        if label not in ('plan()', HPIPM_OWN):
            parts_hot += float(np.sum(hot[label])) / len(hot['plan()'])
            parts_cold += float(np.sum(cold[label])) / len(cold['plan()'])
        print(f'| {label} | {len(cold[label])} | {h:.0f} | {c:.0f} | {c / h:.1f}x |')
    rest_hot = float(np.mean(hot['plan()'])) - parts_hot
    rest_cold = float(np.mean(cold['plan()'])) - parts_cold
    print(f'| the rest of plan() (mean per call) | {len(cold["plan()"])} | {rest_hot:.0f} | '
          f'{rest_cold:.0f} | {rest_cold / rest_hot if rest_hot > 0 else math.nan:.1f}x |')


def crossing_time_of(states, limits) -> float | None:
    """When a closed loop's vehicle crossed the stop line (eco_common.crossing, the one
    definition), None when it never does."""
    return crossing_time([now for now, _ in states], [ego.s for _, ego in states],
                         limits.stop_line, [ego.v for _, ego in states])


def time_seed(seed, states, view, limits, every: int) -> Timing:
    timing = Timing('seed-style baseline (rebuild per call)', note=f'every {every}th state')
    for now, ego in states[::every]:
        plan = arr.plan_arrival(ego, view, limits, now)
        if plan.t_p is None or plan.t_p - now < 1.0 or ego.s >= limits.stop_line:
            continue
        t0, c0 = time.perf_counter(), time.thread_time()
        seed.plan(x0=ego.s, v0=ego.v, xf=limits.stop_line, vf=plan.v_p, tf=plan.t_p - now,
                  vmax=limits.v_max, dt=limits.dt, a_lim=limits.a_max, j_lim=limits.j_max)
        timing.add(time.perf_counter() - t0, time.thread_time() - c0)
    return timing


def fuel_check(opt_planner, states, view, limits, every: int):
    """Max relative fuel difference of the QP plan to an IPOPT tol 1e-8 solve, same targets."""
    problem = opt_planner.problem
    ref = IpoptBackend(problem, tol=1e-8)
    qp = opt_planner.backend
    worst = 0.0
    n = 0
    for now, ego in states[::every]:
        plan = arr.plan_arrival(ego, view, limits, now, with_critical_time=False)
        tg = targets_for(plan, ego, now, problem,
                         float(opt_planner.params['arrival_speed_tolerance']),
                         float(opt_planner.params['free_arrival_margin']))
        guess = opt_planner._analytical(ego, view, now, problem.N * limits.dt)
        warm = problem.guess_from(guess.s, guess.v, guess.a)
        a = qp.solve(tg, warm)
        b = ref.solve(tg, warm)
        if not (a.success and b.success):
            continue
        fa, fb = problem.fuel_of(a.raw), problem.fuel_of(b.raw)
        worst = max(worst, abs(fa - fb) / fb)
        n += 1
    return worst, n


def run_planner_bench(args) -> list[Headline]:
    """Prints the detailed table; returns the headline figures: the QP replan time beside
    the seed-style baseline, and the fuel difference to the tight IPOPT solve."""
    limits = PlannerLimits()
    view = SignalView(reference_spat())
    rows: list[Timing] = []
    opt_states = None
    opt_planner = None
    variants = [('stop_and_go', {}), ('analytical', {}), ('optimization', {'qp_solver': 'hpipm'}),
                ('optimization', TODAY)]
    if not args.no_ipopt:
        variants.append(('optimization', {'qp_solver': 'ipopt', 'tol': 1e-6, 'iter_max': 3000,
                                          'deadline_ms': 1e4}))
    for name, params in variants:
        timing, states, planner = closed_loop(name, params, view, limits)
        if name == 'optimization' and params['qp_solver'] == 'ipopt':
            timing.label = 'optimization, built-once IPOPT (tol 1e-6)'
        if params is TODAY:
            timing.label = TODAY_LABEL
            today_states = states
        elif name == 'optimization' and params['qp_solver'] == 'hpipm':
            timing.label = 'optimization, QP (HPIPM), built once'
            opt_states, opt_planner = states, planner
        rows.append(timing)
        print(f'  {timing.label}: {len(timing.ms)} replans', file=sys.stderr)
    seed_path = pathlib.Path(args.seed_path)
    try:
        seed = load_seed(seed_path)
        rows.append(time_seed(seed, opt_states, view, limits, args.seed_every))
    except FileNotFoundError:
        print(f'seed-style baseline not found at {seed_path}', file=sys.stderr)
    worst, n_fuel = fuel_check(opt_planner, opt_states, view, limits, args.fuel_every)
    today_row = rows[3]
    agreements = [agreement('reference experiment', {'qp_solver': 'hpipm'}, today_states,
                            today_row.reports, view)]
    paced = []
    if args.paced_states > 0:
        for label, params in (('optimization, QP (HPIPM), built once', {'qp_solver': 'hpipm'}),
                              (TODAY_LABEL, TODAY)):
            paced.append(time_paced(label, params, opt_states, view,
                                    args.paced_period_ms * 1e-3, args.paced_states))
            print(f'  {label}, paced: {len(paced[-1].ms)} replans', file=sys.stderr)
    parts = None
    if args.breakdown:
        parts = breakdown(opt_states, view, args.paced_period_ms * 1e-3,
                          args.paced_states or 300)
        print('  breakdown: back to back and paced', file=sys.stderr)
    lead_rows: list[tuple[BenchLead, Timing]] = []
    if not args.no_lead:
        for name, params, lead in LEAD_VARIANTS:
            timing, lead_states, _planner = closed_loop(name, params, view, limits, lead=lead)
            timing.label = ('optimization, QP (HPIPM)' if name == 'optimization' else name)
            lead_rows.append((lead, timing))
            if name == 'optimization':
                agreements.append(agreement(lead.label(), params, lead_states, timing.reports,
                                            view))
            print(f'  {timing.label}, {lead.label()}: {len(timing.ms)} replans', file=sys.stderr)
    opt = rows[2]
    print(f'\nPlanner replan time, reference experiment, horizon N = {opt_planner.problem.N} '
          f'steps of {limits.dt} s, perfect tracking, {len(opt.ms)} replans per plugin')
    print(f'host: {platform.node()} {platform.machine()}, {os.cpu_count()} CPUs, '
          f'python {platform.python_version()}, load average '
          f'{" ".join(f"{x:.2f}" for x in os.getloadavg())}\n')
    print('| planner | calls | wall median ms | wall p99 ms | CPU median ms | CPU p99 ms | '
          'fallbacks | wall median / QP | CPU median / QP |')
    print('|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(f'| {r.label}{" (" + r.note + ")" if r.note else ""} | {len(r.ms)} | '
              f'{r.median:.2f} | {r.p99:.2f} | {r.cpu_median:.2f} | {r.cpu_p99:.2f} | '
              f'{r.fallbacks} | {r.median / opt.median:.1f}x | '
              f'{r.cpu_median / opt.cpu_median:.1f}x |')
    print(f'\nQP fuel vs IPOPT tol 1e-8 on the same inputs ({n_fuel} states): '
          f'max relative difference {worst * 100:.4f} %')
    grid = opt_planner.problem
    print(f'\nThe default grid ({grid.N} stages: {opt_planner.settings.fine_steps} of '
          f'{limits.dt} s, then {opt_planner.settings.coarse_steps * limits.dt:g} s) against '
          f"today's (360 of {limits.dt} s), each replaying the same states with its own warm "
          'starts:\n')
    print('| states | calls | planned fuel, max rel. difference | planned arrival, max '
          "difference s | calls today's solves and the default does not | arrivals lost |")
    print('|---|---|---|---|---|---|')
    for g in agreements:
        print(f'| {g.label} | {g.calls} | {g.worst_fuel * 100:.4f} % | {g.worst_arrival:.3f} | '
              f'{g.lost} | {g.arrival_lost} |')
    t_new, t_today = crossing_time_of(opt_states, limits), crossing_time_of(today_states,
                                                                             limits)
    def at(t):
        return 'never' if t is None else f'{t:.3f} s'
    print(f'closed loop, reference experiment: crossed the stop line at {at(t_new)} '
          f"(default), {at(t_today)} (today's)")
    fuel_ok = all(g.worst_fuel <= 0.001 for g in agreements)
    arrival_ok = (all(g.worst_arrival <= 0.1 and not g.arrival_lost for g in agreements)
                  and t_new is not None and t_today is not None
                  and abs(t_new - t_today) <= 0.1 + 1e-9)
    lost = sum(g.lost for g in agreements)
    print(f'acceptance (issue 26): replan p99 <= 1 ms: wall {"yes" if opt.p99 <= 1.0 else "NO"} '
          f'({opt.p99:.2f} ms; today\'s {today_row.p99:.2f} ms, {today_row.p99 / opt.p99:.1f}x), '
          f'CPU {"yes" if opt.cpu_p99 <= 1.0 else "NO"} ({opt.cpu_p99:.2f} ms; today\'s '
          f'{today_row.cpu_p99:.2f} ms); planned fuel within 0.1 %: '
          f'{"yes" if fuel_ok else "NO"} '
          f'({max(g.worst_fuel for g in agreements) * 100:.4f} %); arrival within 0.1 s: '
          f'{"yes" if arrival_ok else "NO"} '
          f'({max(g.worst_arrival for g in agreements):.3f} s); no fallback where today\'s '
          f'solves: {"yes" if lost == 0 else "NO"} ({lost})')
    if paced:
        print(f'\nPaced like the node: the reference states replayed at one call every '
              f'{args.paced_period_ms:g} ms (the same planners, fresh; back to back above):\n')
        print('| planner | calls | wall median ms | wall p99 ms | CPU median ms | CPU p99 ms | '
              'fallbacks | wall p99 / back to back |')
        print('|---|---|---|---|---|---|---|---|')
        for r, hot in zip(paced, (opt, today_row), strict=True):
            print(f'| {r.label} ({r.note}) | {len(r.ms)} | {r.median:.2f} | {r.p99:.2f} | '
                  f'{r.cpu_median:.2f} | {r.cpu_p99:.2f} | {r.fallbacks} | '
                  f'{r.p99 / hot.p99:.1f}x |')
    if parts is not None:
        print_breakdown(*parts, args.paced_period_ms)
    lead_opt = None
    if lead_rows:
        print('\nBehind a vehicle ahead, same experiment and process (API 3 plugins are told '
              'of the lead; gap and rule judged against the true lead, rule s + h v <= '
              f'lead - d0 with d0 {FOLLOW_MIN_GAP_M:g} m, h {FOLLOW_TIME_GAP_S:g} s):\n')
        print('| planner | lead | calls | wall median ms | wall p99 ms | CPU median ms | '
              'CPU p99 ms | fallbacks | closest gap m | max over the rule m | '
              'wall p99 / no-lead p99 |')
        print('|---|---|---|---|---|---|---|---|---|---|---|')
        for lead, r in lead_rows:
            base = opt if r.label.startswith('optimization') else rows[1]
            print(f'| {r.label} | {lead.label()} | {len(r.ms)} | {r.median:.2f} | '
                  f'{r.p99:.2f} | {r.cpu_median:.2f} | {r.cpu_p99:.2f} | {r.fallbacks} | '
                  f'{r.min_gap:.2f} | {r.rule_excess:+.2f} | {r.p99 / base.p99:.2f}x |')
        for lead, r in lead_rows:
            if r.causes:
                print(f'fallbacks, {r.label}, {lead.label()}: '
                      + ', '.join(f'{n}x {cause}' for cause, n in r.causes.most_common()))
        lead_opt = next(r for lead, r in lead_rows
                        if r.label.startswith('optimization') and lead.kind == 'queue')
    seed_row = rows[-1] if rows[-1].label.startswith('seed') else None
    ratio = seed_row.median / opt.median if seed_row else float('nan')
    cpu_ratio = seed_row.cpu_median / opt.cpu_median if seed_row else float('nan')
    print(f'acceptance: QP p99 <= 5 ms: wall {"yes" if opt.p99 <= 5.0 else "NO"} '
          f'({opt.p99:.2f} ms), CPU {"yes" if opt.cpu_p99 <= 5.0 else "NO"} '
          f'({opt.cpu_p99:.2f} ms); >= 50x faster than seed-style (median): wall '
          f'{ratio:.0f}x, CPU {cpu_ratio:.0f}x; fuel within 0.5 %: '
          f'{"yes" if worst <= 0.005 else "NO"} ({worst * 100:.4f} %)')
    lead_ratio = lead_opt.p99 / opt.p99 if lead_opt is not None else float('nan')
    if lead_opt is not None:
        print(f'acceptance: QP p99 with the lead within 1.5x of the one without: wall '
              f'{"yes" if lead_ratio <= 1.5 else "NO"} ({lead_opt.p99:.2f} / {opt.p99:.2f} ms '
              f'= {lead_ratio:.2f}x), CPU '
              f'{"yes" if lead_opt.cpu_p99 <= 1.5 * opt.cpu_p99 else "NO"} '
              f'({lead_opt.cpu_p99:.2f} / {opt.cpu_p99:.2f} ms); '
              f'{lead_opt.fallbacks} fallbacks')
    seed_stat = (Stat.median_p99(seed_row.ms, 'ms', label='seed-style, rebuilt per call',
                                 n_of='calls') if seed_row else None)
    headlines = [
        Headline('planner', 'optimization (QP) replan, wall',
                 Stat.median_p99(opt.ms, 'ms', n_of='replans'), seed_stat,
                 note=(f'{ratio:.0f}× faster, medians' if seed_row
                       else f'seed-style baseline not found at {seed_path}')),
        Headline('planner', 'optimization (QP) replan, CPU of the thread',
                 Stat.median_p99(opt.cpu_ms, 'ms', n_of='replans'),
                 Stat.median_p99(seed_row.cpu_ms, 'ms', label='seed-style', n_of='calls')
                 if seed_row else None,
                 note=f'{cpu_ratio:.0f}× faster, medians' if seed_row else ''),
        Headline('planner', 'QP fuel vs IPOPT tol 1e-8, max rel. difference',
                 Stat.value(worst * 100, '%', n=n_fuel, n_of='states', digits=4)),
        Headline('planner', "optimization (QP) replan beside today's grid, wall",
                 Stat.median_p99(opt.ms, 'ms', n_of='replans'),
                 Stat.median_p99(today_row.ms, 'ms', label="today's uniform N = 360",
                                 n_of='replans'),
                 note=f'p99 {today_row.p99 / opt.p99:.1f}× lower'),
    ]
    if paced:
        headlines.append(Headline(
            'planner', f'optimization (QP) replan paced, one call every '
                       f'{args.paced_period_ms:g} ms, wall',
            Stat.median_p99(paced[0].ms, 'ms', n_of='replans'),
            Stat.median_p99(paced[1].ms, 'ms', label="today's uniform N = 360, paced",
                            n_of='replans'),
            note=f'p99 {paced[1].p99 / paced[0].p99:.1f}× lower'))
    if lead_opt is not None:
        headlines.append(Headline(
            'planner', 'optimization (QP) replan behind a lead, wall',
            Stat.median_p99(lead_opt.ms, 'ms', n_of='replans'),
            Stat.median_p99(opt.ms, 'ms', label='no lead, same run', n_of='replans'),
            note=f'p99 {lead_ratio:.2f}× the one without'))
    return headlines


def _at_least(low, kind):
    """An argparse type: a finite number of `kind`, at least `low` (one line otherwise)."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not math.isfinite(value) or value < low:
            raise argparse.ArgumentTypeError(f'{text!r}: a finite {kind.__name__} of at least '
                                             f'{low} is expected')
        return value
    return parse


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument('--seed-path', default=os.environ.get('ECO_SEED_PLANNER',
                                                         str(default_seed_path())),
                   help='seed_style_planner.py (default ../shared/anchors/...)')
    p.add_argument('--seed-every', type=int, default=10,
                   help='time the seed-style baseline on every k-th replanning state')
    p.add_argument('--fuel-every', type=int, default=25,
                   help='compare fuel with the IPOPT reference on every k-th state')
    p.add_argument('--no-ipopt', action='store_true',
                   help='leave out the built-once IPOPT row (its closed loop is most of the '
                        'run time; the quick size)')
    p.add_argument('--no-lead', action='store_true',
                   help='leave out the runs behind a vehicle ahead')
    p.add_argument('--paced-states', type=_at_least(0, int), default=300,
                   help="replay this many reference states at the node's pace (one call "
                        'every --paced-period-ms: 30 s for 300), the default grid and '
                        "today's; 0: none")
    p.add_argument('--paced-period-ms', type=_at_least(0.0, float), default=100.0,
                   help="the pace: one call every this many ms (the node's replan_period)")
    p.add_argument('--breakdown', action='store_true',
                   help="also time the default planner's replan part by part, back to back "
                        'and at the pace, over --paced-states states (300 when 0)')
    return p


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='python -m eco_planner_pkg.bench',
                                     description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    add_arguments(sub.add_parser('planner', help='planner replan-time benchmark'))
    run_planner_bench(parser.parse_args(args))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
