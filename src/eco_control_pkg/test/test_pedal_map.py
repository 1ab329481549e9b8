"""Pedal mapping: the inverse model against the real vehicle model, the calibrated CSV
maps, and the shaper's guarantees (mutual exclusion, rate limits, hysteresis)."""
from __future__ import annotations

import math

import pytest
from dbw_can_bridge.vehicle_model import (
    Disturbances,
    LongitudinalVehicle,
    load_vehicle_params,
    vehicle_params_from_mapping,
)
from eco_control_pkg.calibration import write_csvs
from eco_control_pkg.parameters import load_tracker_yaml, make_pedal_map
from eco_control_pkg.pedal_map import (
    CalibratedPedalMap,
    CalibrationError,
    GradeProfile,
    ModelPedalMap,
    PedalLimits,
    PedalRequest,
    PedalShaper,
    load_throttle_csv,
)
from hypothesis import given, settings
from hypothesis import strategies as st

PARAMS = load_vehicle_params('default')
DT = 0.02


def steady_accel(throttle: float, brake: float, v: float, params=PARAMS, s: float = 50.0):
    """Acceleration of the real vehicle model with settled actuators at speed v."""
    veh = LongitudinalVehicle(params, Disturbances(), s0=s, v0=v)
    veh.powertrain.settle(throttle)
    veh.brake.settle(brake)
    return veh.step(0.01, throttle, brake).a


@pytest.mark.parametrize('v', [1.0, 5.0, 10.0, 15.0])
@pytest.mark.parametrize('a_cmd', [-3.0, -0.8, -0.2, 0.0, 0.3, 1.0, 1.8])
def test_inverse_model_realises_the_commanded_acceleration(v, a_cmd):
    req = ModelPedalMap(PARAMS).request(a_cmd, v, 50.0)
    assert req.throttle_pct == 0.0 or req.brake_decel == 0.0
    assert steady_accel(req.throttle_pct, req.brake_decel, v) == pytest.approx(a_cmd, abs=0.01)


def test_grade_compensation_holds_speed_on_a_hill():
    hill = vehicle_params_from_mapping(
        {**PARAMS.__dict__, 'grade_pct': 4.0, 'name': 'hill'}, 'hill')
    flat_map = ModelPedalMap(PARAMS)
    graded_map = ModelPedalMap(PARAMS, grade=GradeProfile((0.0, 1000.0), (4.0, 4.0)))
    flat = flat_map.request(0.0, 8.0, 50.0)
    graded = graded_map.request(0.0, 8.0, 50.0)
    assert steady_accel(graded.throttle_pct, 0.0, 8.0, hill) == pytest.approx(0.0, abs=0.01)
    assert steady_accel(flat.throttle_pct, 0.0, 8.0, hill) < -0.3  # without it: slows down


def test_shipped_calibrated_maps_match_the_default_vehicle():
    """The example CSVs in config/ (pedal_map: calibrated) invert the default vehicle."""
    values = {**load_tracker_yaml(), 'pedal_map': 'calibrated'}
    cal = make_pedal_map(values)
    assert isinstance(cal, CalibratedPedalMap)
    for v in (0.5, 3.0, 7.0, 12.0, 19.0):
        for a_cmd in (-2.5, -0.5, 0.2, 1.2):
            req = cal.request(a_cmd, v, 10.0)
            # The tables are 2 m/s x a few % apart: linear interpolation costs a little.
            assert steady_accel(req.throttle_pct, req.brake_decel, v, s=10.0) == \
                pytest.approx(a_cmd, abs=0.05), (v, a_cmd, req)


def test_calibrated_maps_written_for_a_vehicle_round_trip(tmp_path):
    throttle_csv, brake_csv = write_csvs(PARAMS, tmp_path, 'probe')
    cal = CalibratedPedalMap.from_files(throttle_csv, brake_csv)
    model = ModelPedalMap(PARAMS)
    for v in (2.0, 10.0):  # on grid speeds the two inverses agree closely
        for a_cmd in (-1.0, 0.5):
            c, m = cal.request(a_cmd, v, 0.0), model.request(a_cmd, v, 0.0)
            assert c.throttle_pct == pytest.approx(m.throttle_pct, abs=1.0)
            assert c.brake_decel == pytest.approx(m.brake_decel, abs=0.01)


def test_malformed_calibration_is_rejected_with_the_file_named(tmp_path):
    bad = tmp_path / 'bad.csv'
    bad.write_text('speed_mps,throttle_pct,accel_mps2\n0,0,0\n0,10,-1\n5,0,0\n5,10,1\n')
    with pytest.raises(CalibrationError, match='bad.csv.*increase'):
        load_throttle_csv(bad)
    with pytest.raises(CalibrationError, match='missing columns'):
        bad.write_text('v,p\n1,2\n')
        load_throttle_csv(bad)


def test_hysteresis_keeps_the_pedal_side_in_the_band():
    limits = PedalLimits()
    shaper = PedalShaper(limits)
    shaper.shape(PedalRequest(0.5, 20.0, 0.0), DT)
    assert not shaper.braking_side
    shaper.shape(PedalRequest(limits.to_brake_below / 2, 0.0, 0.04), DT)  # inside the band
    assert not shaper.braking_side
    shaper.shape(PedalRequest(limits.to_brake_below * 2, 0.0, 0.16), DT)
    assert shaper.braking_side
    shaper.shape(PedalRequest(limits.to_throttle_above / 2, 1.0, 0.0), DT)
    assert shaper.braking_side
    for _ in range(50):
        out = shaper.shape(PedalRequest(limits.to_throttle_above / 2, 1.0, 0.0), DT)
    assert out.throttle_pct == 0.0 and out.brake_decel == 0.0  # coasting, not chattering


def test_switch_from_throttle_to_brake_releases_the_throttle_first():
    limits = PedalLimits()
    shaper = PedalShaper(limits)
    for _ in range(100):
        shaper.shape(PedalRequest(1.0, 30.0, 0.0), DT)
    seen_brake = False
    for _ in range(100):
        out = shaper.shape(PedalRequest(-3.0, 0.0, 3.0), DT)
        if out.brake_decel > 0:
            seen_brake = True
        assert out.throttle_pct == 0.0 or out.brake_decel == 0.0
        if not seen_brake:
            assert out.throttle_pct > 0.0 or out.brake_decel == 0.0
    assert out.brake_decel == pytest.approx(3.0)


requests = st.builds(
    PedalRequest,
    drive=st.floats(-10, 10, allow_nan=False),
    throttle_pct=st.floats(0, 100, allow_nan=False),
    brake_decel=st.floats(0, 8, allow_nan=False))


@settings(max_examples=300, deadline=None, database=None)
@given(st.lists(st.tuples(requests, st.floats(0.001, 0.1)), min_size=1, max_size=80))
def test_shaper_never_applies_both_pedals_and_respects_rate_limits(sequence):
    limits = PedalLimits()
    shaper = PedalShaper(limits)
    prev = shaper.pedals
    for req, dt in sequence:
        out = shaper.shape(req, dt)
        assert out.throttle_pct == 0.0 or out.brake_decel == 0.0
        tol = 1e-9
        assert out.throttle_pct - prev.throttle_pct <= limits.throttle_rate_up * dt + tol
        assert prev.throttle_pct - out.throttle_pct <= limits.throttle_rate_down * dt + tol
        assert out.brake_decel - prev.brake_decel <= limits.brake_rate_up * dt + tol
        assert prev.brake_decel - out.brake_decel <= limits.brake_rate_down * dt + tol
        assert 0.0 <= out.throttle_pct <= 100.0 and 0.0 <= out.brake_decel <= 8.0
        assert math.isfinite(out.throttle_pct) and math.isfinite(out.brake_decel)
        prev = out
