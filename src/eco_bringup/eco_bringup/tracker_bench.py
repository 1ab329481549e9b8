"""Closed-loop figures of the tracker beside a textbook baseline, from one run (no ROS).

    eco-bench tracker [--no-rolling]               # prints the Markdown table of the docs
    python -m eco_bringup.tracker_bench [--no-rolling]   # the same

Tracker: config/tracker.yaml as shipped. Baseline: the same pedal mapping and actuator
rules, but a textbook speed P loop (a = kp_v·(v_ref − v), kp_v = 1.0): no feed-forward,
no position term, no integral, no delay compensation. Vehicle: dbw_can_bridge "default".
Plans: the scenario-1 plans of the optimization and stop_and_go planners, made once at t0
and reissued (as in the tests), and the optimization planner replanning every 0.1 s from
the simulated state ("rolling").

It lives in eco_bringup because it drives the tracker with the real planners and SPaT
generator, and only eco_bringup may import all of them (docs/ARCHITECTURE.md, package DAG).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from dbw_can_bridge.vehicle_model import Disturbances, LongitudinalVehicle, load_vehicle_params
from eco_common.bench_figures import Headline, Stat
from eco_common.trajectory import EgoState, Trajectory
from eco_control_pkg.closed_loop import ClosedLoopLog, ReissuedPlan, run_closed_loop
from eco_control_pkg.controller import LongitudinalController
from eco_control_pkg.parameters import controller_config, load_tracker_yaml, make_pedal_map
from eco_control_pkg.reference_plans import (
    ENTRY_SPEED,
    RED_S,
    STOP_LINE,
    extend_at_constant_speed,
)
from eco_planner_pkg.plugin_api import PlannerLimits, SignalView
from eco_planner_pkg.registry import load_planner
from spat_sim.offline import OfflineSpat
from spat_sim.signal_plan import SignalPlan

WINDOW_S = 45.0
RUN_UP_S = 2.1


class RollingPlanner:
    """A planner plugin called every `period` from the simulated state, SPaT anchored at t0."""

    def __init__(self, name: str = 'optimization', period: float = 0.1):
        # As on the vehicle: the real-time deadline and its analytical fallback stay on.
        self.plugin = load_planner(name, PlannerLimits().as_dict())
        self.period = period
        self.plan = None
        self._spat = None
        self._next = 0.0
        self.solve_s: list[float] = []

    def __call__(self, now, state, t0):
        if t0 is None:
            return None
        if self._spat is None:
            self._spat = OfflineSpat(SignalPlan(), anchor=t0)
            self._next = now
        if now >= self._next - 1e-9:
            self._next = now + self.period
            started = time.perf_counter()
            self.plan = self.plugin.plan(EgoState(state.s, state.v, state.a, now),
                                         SignalView(self._spat.document_at(now)), now)
            self.solve_s.append(time.perf_counter() - started)
        return self.plan


def scenario1_planner_plan(planner: str = 'optimization',
                           horizon: float = 60.0) -> Trajectory:
    """The named planner's nominal scenario-1 plan from t0 = 0: the vehicle at s = 0 with
    5 m/s as the 34.8 s red begins (METHOD.md reference experiment), no extension."""
    doc = OfflineSpat(SignalPlan(), anchor=0.0).document_at(0.0)
    # The optimization planner swaps in its analytical fallback when a solve overruns its
    # real-time deadline (a cold first solve, a loaded machine): offline, the reference
    # must be the optimizer's own plan every time.
    params = {**PlannerLimits().as_dict(), 'deadline_ms': 10000.0}
    plan = load_planner(planner, params).plan(EgoState(0.0, ENTRY_SPEED, 0.0, 0.0),
                                              SignalView(doc), 0.0)
    if plan.meta.get('fallback'):
        raise RuntimeError(f'{planner} planner fell back: {plan.meta.get("status")}')
    return extend_at_constant_speed(plan, horizon)


def baseline_values(values: dict) -> dict:
    return {**values, 'kff': 0.0, 'kp_s': 0.0, 'ki_s': 0.0, 'kp_v': 1.0,
            'delay_compensation_s': 0.0}


def run(values: dict, plan_source, extra_delay_s: float) -> ClosedLoopLog:
    controller = LongitudinalController(controller_config(values), make_pedal_map(values))
    vehicle = LongitudinalVehicle(load_vehicle_params('default'),
                                  Disturbances(extra_delay_s=extra_delay_s))
    return run_closed_loop(controller, vehicle, plan_source, RUN_UP_S + WINDOW_S)


def figures(log: ClosedLoopLog) -> dict:
    m = log.tracking_mask() & (log.t <= log.t0 + WINDOW_S)
    e_s, e_v = (log.s - log.s_ref)[m], (log.v - log.v_ref)[m]
    before_green = log.t < log.t0 + RED_S
    return {'rmse_s': float(np.sqrt(np.mean(e_s ** 2))),
            'rmse_v': float(np.sqrt(np.mean(e_v ** 2))),
            'max_e_s': float(np.max(np.abs(e_s))),
            'overshoot': float(np.max(log.s[before_green]) - STOP_LINE)}


def add_arguments(ap: argparse.ArgumentParser) -> argparse.ArgumentParser:
    ap.add_argument('--no-rolling', action='store_true', help='skip the rolling-horizon rows')
    return ap


def run_bench(opts) -> list[Headline]:
    """Prints the table; returns the nominal and delayed optimization-plan figures beside
    the textbook baseline (simulated time: one deterministic run each)."""
    tuned = load_tracker_yaml()
    base = baseline_values(tuned)
    fixed = {name: scenario1_planner_plan(name) for name in ('optimization', 'stop_and_go')}
    cases = []
    for delay in (0.0, 0.3):
        for name, plan in fixed.items():
            cases.append((f'{name} plan (fixed)', delay,
                          lambda plan=plan: ReissuedPlan(lambda _s, plan=plan: plan)))
        if not opts.no_rolling:
            cases.append(('optimization, replanned every 0.1 s', delay, RollingPlanner))
    print('| plan | extra delay | tracker RMSE s / v | tracker max abs e_s | tracker stop-line '
          'margin | baseline RMSE s / v | baseline max abs e_s | baseline stop-line margin |')
    print('|---|---|---|---|---|---|---|---|')
    measured = {}
    for label, delay, make_source in cases:
        row = [figures(run(vals, make_source(), delay)) for vals in (tuned, base)]
        measured[label, delay] = row
        cells = []
        for f in row:
            cells += [f'{f["rmse_s"]:.3f} m / {f["rmse_v"]:.3f} m/s', f'{f["max_e_s"]:.2f} m',
                      f'{f["overshoot"]:+.2f} m']
        print(f'| {label} | {delay:.1f} s | ' + ' | '.join(cells) + ' |')
    print('\nstop-line margin: max s before green − 160 m (> 0 is an overshoot on red).')

    def stat(value: float, unit: str, label: str = '', digits: int = 3) -> Stat:
        return Stat.value(value, unit, label=label, digits=digits,
                          n_of='run (simulated time, deterministic)')

    out = []
    for delay, what in ((0.0, 'nominal'), (0.3, '+0.3 s actuator delay')):
        ours, textbook = measured['optimization plan (fixed)', delay]
        out.append(Headline('tracker', f'position RMSE, optimization plan, {what}',
                            stat(ours['rmse_s'], 'm'), stat(textbook['rmse_s'], 'm', 'speed-P')))
        out.append(Headline('tracker', f'speed RMSE, optimization plan, {what}',
                            stat(ours['rmse_v'], 'm/s'),
                            stat(textbook['rmse_v'], 'm/s', 'speed-P')))
    ours, textbook = measured['stop_and_go plan (fixed)', 0.0]
    out.append(Headline('tracker', 'stop-line margin, planned red stop, nominal',
                        stat(ours['overshoot'], 'm', digits=2),
                        stat(textbook['overshoot'], 'm', 'speed-P', digits=2)))
    return out


def main(args=None) -> int:
    ap = add_arguments(argparse.ArgumentParser(prog='python -m eco_bringup.tracker_bench',
                                               description=__doc__.splitlines()[0]))
    run_bench(ap.parse_args(args))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

