"""Lockstep simulator and eco-sweep, with the real cores: SPaT generator and V2X channel,
planner plugins (the HPIPM QP), tracker core, DBW codec, ECU core and vehicle model."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from eco_bringup.schema import CardError
from eco_bringup.sim.lockstep import (
    START_TIME_S,
    LockstepConfig,
    crossed_on_green,
    mode_share,
    run_lockstep,
    tracking_bound_m,
)
from eco_bringup.sim.sweep_cli import main as sweep_main
from eco_control_pkg.controller import Mode

RED_S = 34.8


def _card(planner='optimization', extension=0.0, **extra):
    card = {'planner': {'plugin': planner},
            'scenario': {'red_extension': {'seconds': extension}}}
    card.update(extra)
    return card


@pytest.fixture(scope='module')
def nominal():
    return run_lockstep(LockstepConfig.from_card(_card()))


@pytest.fixture(scope='module')
def extended():
    return run_lockstep(LockstepConfig.from_card(_card(extension=4.0)))


def test_nominal_optimization_run_crosses_on_green_with_g_near_one(nominal):
    r = nominal
    cfg = r.config
    assert r.end_reason == 'exit point reached'
    assert r.executed.s[-1] >= cfg.exit_s
    # lifecycle: held at s0 until the tracker engaged the ECU, entry speed until s = 0
    assert r.truth.s[0] == pytest.approx(-10.0)
    assert r.t0 is not None and 2.0 < r.t0 - START_TIME_S < 3.0
    assert r.report.executed.t_start == pytest.approx(r.t0, abs=0.011)
    assert mode_share(r, Mode.HOLD_ENTRY_SPEED) > 0 and mode_share(r, Mode.TRACKING) > 0.9
    assert r.tracker_errors == []
    # the signal as it ran: green when the vehicle crossed the line, red until t0 + 34.8 s
    assert crossed_on_green(r), r.crossing
    assert r.crossing.t >= r.t0 + RED_S
    assert 0.0 < r.crossing.margin_s < 1.0
    # the evaluation is eco-eval's, and G is near 1 (the run executes what it planned)
    rep = r.report
    assert rep.kind == 'G'
    g = r.indicator()
    assert g is not None and math.isfinite(g) and abs(g - 1.0) < 0.01, g
    assert rep.executed.utility > rep.benchmark.utility  # the eco plan beats stop-and-go
    bound = tracking_bound_m(cfg)
    assert rep.tracking.rmse_s < 0.05 * bound and rep.tracking.max_abs_e_s < bound
    # every plan, stamped at its planning time, every δ
    stamps = np.array([p.stamp for p in r.plans])
    assert np.allclose(np.diff(stamps), 0.1, atol=1e-6)
    assert all(p.t[0] == pytest.approx(p.stamp) for p in r.plans)
    assert rep.stitched.delta_median == pytest.approx(0.1, abs=1e-6)


def test_same_seed_same_run_and_the_seed_matters():
    # noise on the ECU's speed/accel and a lossy V2X channel: every random stream in play
    card = _card('analytical', vehicle={'disturbance': {'speed_noise': 0.05,
                                                        'accel_noise': 0.1}},
                 scenario={'v2x': {'loss': 0.2, 'latency_s': 0.05,
                                   'latency_jitter_s': 0.05}})
    first = run_lockstep(LockstepConfig.from_card(card, {'run.seed': 7}))
    again = run_lockstep(LockstepConfig.from_card(card, {'run.seed': 7}))
    other = run_lockstep(LockstepConfig.from_card(card, {'run.seed': 8}))
    for name in ('t', 's', 'v', 'a'):
        assert np.array_equal(getattr(first.executed, name), getattr(again.executed, name))
    assert len(first.plans) == len(again.plans)
    assert all(np.array_equal(p.s, q.s) for p, q in zip(first.plans, again.plans, strict=True))
    assert [t for t, _d in first.spat] == [t for t, _d in again.spat]
    assert first.indicator() == again.indicator()
    assert first.report.executed.utility == again.report.executed.utility
    assert len(first.spat) < 0.9 * first.spat_generated  # the loss did act
    assert not np.array_equal(first.executed.v[:200], other.executed.v[:200])
    assert [t for t, _d in first.spat] != [t for t, _d in other.spat]


def test_red_extension_of_4_s_changes_the_revision_and_still_crosses_on_green(nominal,
                                                                              extended):
    r = extended
    assert r.end_reason == 'exit point reached'
    # the extension fired inside the window: a new revision reached the planner
    assert len(r.report.spat_revisions) >= 2
    assert max(r.revisions) > max(doc.revision for t, doc in r.spat if t <= r.t0)
    # and it carries a red 4 s longer: the green starts 4 s later than in scenario 1
    last, last_nominal = r.spat[-1][1], nominal.spat[-1][1]
    green = next(e for e in last.groups[0].events if e.state == 'green')
    green_nominal = next(e for e in last_nominal.groups[0].events if e.state == 'green')
    assert (green.start - r.t0) - (green_nominal.start - nominal.t0) == pytest.approx(4.0,
                                                                                       abs=1e-3)
    assert crossed_on_green(r), r.crossing
    assert r.crossing.t >= r.t0 + RED_S + 4.0
    assert r.report.kind == 'G'
    g = r.indicator()
    assert g is not None and abs(g - 1.0) < 0.05, g
    assert r.report.benchmark.utility < nominal.report.benchmark.utility  # J^B waits longer


def test_analytical_planner_completes():
    r = run_lockstep(LockstepConfig.from_card(_card('analytical')))
    assert r.end_reason == 'exit point reached'
    assert r.report is not None and r.evaluation_error == ''
    g = r.indicator()
    # Each cubic replan jumps in acceleration (METHOD.md); with plan continuity the tracker
    # executes those jumps with lag, so part of the promised gain is lost: G = 0.967 with
    # seed 1. (Before continuity each replan restarted from the measured state and G read
    # 1.000 whatever happened.)
    assert g is not None and 0.9 < g < 1.0, g
    assert r.report.tracking.rmse_s < 0.05 * tracking_bound_m(r.config)
    # the cubic aims green_start_margin (0.3 s) into green, so a tracking lead cannot turn
    # the arrival into a crossing on red; the plan grid may add up to one dt
    assert r.crossing.margin_s > 0.2, r.crossing
    assert r.crossing.t - r.t0 == pytest.approx(RED_S + 0.3, abs=0.15)


def test_card_sections_are_checked():
    with pytest.raises(CardError, match='scenario.red_extention'):
        LockstepConfig.from_card({'scenario': {'red_extention': {'seconds': 2.0}}})
    with pytest.raises(CardError, match='planner.params.continuity.enabeld'):
        LockstepConfig.from_card({'planner': {'params': {'continuity.enabeld': False}}})
    off = LockstepConfig.from_card({'planner': {'params': {'continuity.enabled': False}}})
    assert off.params['planner']['continuity.enabled'] is False
    with pytest.raises(CardError, match='planner.params.replan_perod'):
        LockstepConfig.from_card({'planner': {'params': {'replan_perod': 0.2}}})
    cfg = LockstepConfig.from_card({'vehicle': {'disturbance': {'actuator_lag_s': 0.3}}},
                                   {'run.seed': 5, 'planner.plugin_params.horizon_steps': 300})
    assert cfg.seed == 5 and cfg.params['planner']['optimization.horizon_steps'] == 300
    # the card's lag is added to the vehicle's own, as eco-run does
    assert cfg.params['ecu']['disturbances.throttle_tau_s'] == pytest.approx(0.25 + 0.3)


def test_tiny_sweep_writes_its_files_with_the_aggregate_rows(tmp_path, capsys):
    out = tmp_path / 'sweep'
    rc = sweep_main(['--planners', 'optimization', 'analytical', '--seeds', '2',
                     '--out', str(out)])
    assert rc == 0, capsys.readouterr().err
    data = json.loads((out / 'sweep.json').read_text())
    assert len(data['runs']) == 4 and data['meta']['workers'] == 2
    assert [r['seed'] for r in data['runs']] == [1, 2, 1, 2]  # job order, not finish order
    cells = {c['planner']: c for c in data['cells']}
    assert set(cells) == {'optimization', 'analytical'}
    for cell in cells.values():
        assert cell['indicator'] == 'G' and cell['n'] == 2 and cell['n_defined'] == 2
        assert abs(cell['ind_mean'] - 1.0) < 0.05 and cell['ind_std'] >= 0.0
        assert cell['p5'] <= cell['p50'] <= cell['p95']
        assert cell['ind_ci_low'] <= cell['ind_mean'] <= cell['ind_ci_high']
    with open(out / 'summary.csv', newline='') as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 and all(r['ind_mean'] and r['U(J^B)_mean'] and r['RMSE_s_mean']
                                  for r in rows)
    text = (out / 'summary.md').read_text()
    assert 'G = ' in text and '| optimization |' in text and '| analytical |' in text
    assert (out / 'rows.parquet').is_file()
    assert (out / 'sweep_indicators.png').stat().st_size > 5000


def test_the_lockstep_grade_case_no_longer_crawls():
    # A 1 % grade the tracker does not know about: with every plan restarted from the
    # measured state the optimization plans decayed to a standstill (54.9 s to the exit
    # point instead of 38.5 s); with continuity the tracker's integrator takes the grade.
    result = run_lockstep(LockstepConfig.from_card(
        _card('optimization'), {'vehicle.disturbance.grade_pct': 1.0, 'run.seed': 1}))
    assert result.end_reason == 'exit point reached'
    assert result.report.executed.t_pass < 42.0, result.report.executed.t_pass


def test_the_planner_reads_spat_with_its_own_size_limit():
    """The lockstep hands /spat to the planner and the tracker under each node's
    spat_max_bytes, as their nodes decode it: an oversized document is rejected unparsed."""
    card = _card('analytical')
    card.setdefault('scenario', {})['spat_params'] = {'horizon_cycles': 6}  # ~1680 bytes
    card.setdefault('planner', {}).setdefault('params', {})['spat_max_bytes'] = 1024
    r = run_lockstep(LockstepConfig.from_card(card, {'run.limits.time_s': 3.0}),
                     evaluate=False)
    planned = [st for _t, st in r.planner_status if st['status'].startswith('ok')]
    assert len(planned) > 20  # (the first cycles wait for odometry: error:stale_ego)
    for st in planned:                   # no document reached the plugin: a hold at the line
        assert 'spat_invalid' in st['status'] and st['case'] == 'hold', st
    assert r.spat, 'the recorder still sees every document'
    roomy = run_lockstep(LockstepConfig.from_card(
        {**card, 'planner': {'plugin': 'analytical'}}, {'run.limits.time_s': 3.0}),
        evaluate=False)
    assert roomy.planner_status[-1][1]['status'] == 'ok'


def test_the_heaviest_paper_step_keeps_the_speed_limit_and_the_red_light():
    """paper-vehicle-3, analytical planner, seed 4: without the tracker's envelope the
    vehicle reached 13.06 m/s against v_max 11 and crossed 0.26 s before the green onset
    at 9.19 m/s. With it, the vehicle stays under v_max + margin and crosses on green (or
    stops and waits), and the envelope's interventions are counted."""
    from eco_bringup.ladders import step
    card = _card('analytical', run={'kind': 'robustness', 'seed': 4})
    r = run_lockstep(LockstepConfig.from_card(card, step('paper-vehicle-3')), evaluate=False)
    assert r.end_reason == 'exit point reached'
    assert crossed_on_green(r), r.crossing
    assert r.v_max == pytest.approx(11.0)
    assert r.v_peak <= r.v_max + r.speed_margin, r.v_peak
    assert r.envelope['governor_steps'] > 0
