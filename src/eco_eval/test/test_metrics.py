"""Evaluator cores on synthetic trajectories with hand-computed answers."""
from __future__ import annotations

import numpy as np
import pytest
from eco_common.fuel import FuelModel, UtilityWeights
from eco_common.trajectory import Trajectory

from eco_eval import metrics as M


def traj(t, s, v, a=None, stamp=None):
    t = np.asarray(t, float)
    return Trajectory.from_arrays(t, s, v, np.zeros_like(t) if a is None else a,
                                  float(t[0]) if stamp is None else stamp)


def cruise(v, t_from, t_to, dt=0.1, s0=0.0, t_s0=None):
    t = np.arange(t_from, t_to + dt / 2, dt)
    t_s0 = t_from if t_s0 is None else t_s0
    return traj(t, s0 + v * (t - t_s0), np.full_like(t, v))


def test_fuel_and_utility_at_constant_speed_are_exact():
    cfg = M.EvalConfig(s_end=190.0, weights=UtilityWeights(2.0, 3.0))
    j = cruise(10.0, -1.0, 25.0, t_s0=0.0)          # s = 0 at t = 0, 190 m at 19 s
    m = M.trajectory_metrics(j, cfg)
    fuel = FuelModel()
    rate = fuel.alpha + fuel.beta * 10 + fuel.gamma * 100
    assert m.t_start == pytest.approx(0.0, abs=1e-12)
    assert m.t_pass == pytest.approx(19.0, abs=1e-9)
    assert m.energy == pytest.approx(rate * 19.0, rel=1e-12)
    assert m.utility == pytest.approx(-2.0 * 19.0 - 3.0 * rate * 19.0, rel=1e-12)
    assert m.stops == 0 and m.complete


def test_fuel_with_acceleration_follows_the_quadratic_model():
    # v = 2 + t, a = 1 over [0, 4]: E = ∫ α + β v + γ v² + θ v + η dt, exact for quadratics
    # up to the trapezoid error of γ v², which vanishes as dt → 0
    t = np.linspace(0.0, 4.0, 40001)
    v = 2.0 + t
    f = FuelModel()
    exact = (f.alpha + f.eta) * 4 + (f.beta + f.theta) * (2 * 4 + 8) + f.gamma * (6 ** 3 - 8) / 3
    assert f.energy(t, v, np.ones_like(t)) == pytest.approx(exact, rel=1e-8)


def test_r_is_one_when_executed_equals_the_stitched_plan():
    cfg = M.EvalConfig(s_end=100.0)
    reference = cruise(8.0, 0.0, 20.0, dt=0.05)
    plans = [reference.window(t, t + 5.0) for t in np.arange(0.0, 13.0, 0.5)]
    plans = [Trajectory.from_arrays(p.t, p.s, p.v, p.a, float(p.t[0])) for p in plans]
    executed = reference
    benchmark = traj([0, 10, 20, 30], [0, 50, 50, 130], [5, 0, 0, 8])
    u_exec = M.trajectory_metrics(executed, cfg).utility
    u_bench = M.trajectory_metrics(benchmark, cfg).utility
    stitched = M.stitched_plan(plans, cfg)
    assert stitched.complete
    assert stitched.duration == pytest.approx(12.5, abs=1e-9)
    assert stitched.utility == pytest.approx(u_exec, rel=1e-12)
    r = M.indicator('R', u_exec, u_bench, stitched.utility)
    assert r.value == pytest.approx(1.0, abs=1e-12)


def test_stitched_plan_uses_first_delta_segments_only():
    cfg = M.EvalConfig(s_end=1000.0, weights=UtilityWeights(1.0, 0.0))
    # two plans, each 10 s long: only (0, 2] of the first and the whole second count
    p1 = cruise(5.0, 0.0, 10.0)
    p2 = Trajectory.from_arrays(*(x for x in (p1.t + 2, p1.s + 10, p1.v, p1.a)), stamp=2.0)
    stitched = M.stitched_plan([p2, p1], cfg)
    assert [s.stamp for s in stitched.segments] == [0.0, 2.0]
    assert stitched.segments[0].duration == pytest.approx(2.0)
    assert stitched.duration == pytest.approx(12.0)
    assert stitched.utility == pytest.approx(-12.0)
    assert stitched.delta_median == pytest.approx(2.0)


def test_rmse_of_a_known_offset():
    plan = cruise(6.0, 0.0, 30.0)
    executed = traj(plan.t, plan.s + 1.5, plan.v - 0.25)
    tr = M.tracking_errors(executed, [plan], 0.0, 30.0)
    assert tr.rmse_s == pytest.approx(1.5, abs=1e-9)
    assert tr.rmse_v == pytest.approx(0.25, abs=1e-9)
    assert tr.max_abs_e_s == pytest.approx(1.5, abs=1e-9)


def test_rmse_uses_the_plan_in_force():
    early = cruise(5.0, 0.0, 20.0)
    late = Trajectory.from_arrays(early.t, early.s + 2.0, early.v, early.a, stamp=10.0)
    executed = cruise(5.0, 0.0, 20.0)
    tr = M.tracking_errors(executed, [early, late], 0.0, 20.0)
    before = tr.e_s[tr.t < 10.0 - 1e-9]
    after = tr.e_s[tr.t >= 10.0 - 1e-9]
    assert np.allclose(before, 0.0) and np.allclose(after, -2.0)


def test_window_cut_by_distance_and_stops():
    cfg = M.EvalConfig(s_end=20.0)
    t = np.arange(0.0, 30.0, 0.5)
    v = np.where((t > 5) & (t < 15), 0.0, 2.0)
    s = np.concatenate(([-4.0], -4.0 + np.cumsum(v[:-1] * 0.5)))
    m = M.trajectory_metrics(traj(t, s, v), cfg)
    assert m.t_start == pytest.approx(2.0)   # s crosses 0 at t = 2
    assert m.stops == 1
    assert m.complete


def test_indicator_undefined_without_planned_gain():
    r = M.indicator('G', -10.0, -20.0, -20.0)
    assert r.value is None and 'no gain' in r.reason
    # the fixed part, without this run's figures, that tables over many runs group by
    assert r.cause == M.UNDEFINED_NO_PROMISE and r.reason.startswith(r.cause)
    assert M.indicator('G', -10.0, -20.0, -15.0).cause == ''


def test_a_promise_worse_than_the_benchmark_is_no_indicator():
    """The plans promise less than stop-and-go (U(J*) −61.4 < U(J^B) −49.3) and the run
    did worse still: the ratio would be 1.01, read as 'kept more than promised'."""
    r = M.indicator('G', -61.5, -49.3, -61.4)
    assert r.value is None and '≤ 0' in r.reason and r.text() == 'G undefined'


def test_trajectory_outside_window_is_an_error():
    with pytest.raises(M.EvaluationError, match='never enters'):
        M.trajectory_metrics(cruise(1.0, 0.0, 5.0, s0=-100.0), M.EvalConfig())


def test_count_stops_hysteresis():
    assert M.count_stops(np.array([5, 0.05, 0.3, 0.05, 0.6, 0.0]), 0.1, 0.5) == 2


def test_sensor_noise_at_a_standstill_is_not_counted_as_stops():
    # 50 Hz: 10 s at 8 m/s, 20 s stopped at the line, 10 s away again; a wheel-speed
    # estimate with 0.15 m/s noise (the heaviest ladder step) crosses 0.1 and 0.5 m/s many
    # times while the vehicle stands, and reads as several stops without the averaging
    rng = np.random.default_rng(4)
    v = np.concatenate([np.full(500, 8.0), np.linspace(8, 0, 200), np.zeros(1000),
                        np.linspace(0, 8, 200), np.full(500, 8.0)])
    noisy = v + rng.normal(0.0, 0.15, len(v))
    assert M.count_stops(noisy, 0.1, 0.5) >= 3
    assert M.count_stops(noisy, 0.1, 0.5, smooth_samples=50) == 1
    assert M.count_stops(v, 0.1, 0.5, smooth_samples=50) == 1


def test_joined_flags_reads_indicators_and_report_json_alike():
    indicators = [M.Indicator('R', 0.9, ill_conditioned='small denominator'),
                  M.Indicator('G', 1.1, fallback_plans='30 of 100 cycles'),
                  M.Indicator('G2', 1.0)]
    assert M.joined_flags(indicators, 'ill_conditioned') == 'R: small denominator'
    assert M.joined_flags(indicators, 'fallback_plans', named=False) == '30 of 100 cycles'
    as_json = {'R': {'value': 0.9, 'ill_conditioned': 'a'},
               'G': {'value': 1.1, 'ill_conditioned': 'b', 'fallback_plans': ''}}
    assert M.joined_flags(as_json, 'ill_conditioned') == 'R: a; G: b'
    assert M.joined_flags(as_json, 'ill_conditioned', named=False) == 'a; b'
    assert M.joined_flags(as_json, 'fallback_plans') == ''
