import dataclasses
import math

import numpy as np
import pytest
from dbw_can_bridge.vehicle_model import (
    Disturbances,
    LongitudinalVehicle,
    load_vehicle_params,
    vehicle_params_from_mapping,
)
from hypothesis import given, settings
from hypothesis import strategies as st

DT = 0.01


@pytest.fixture(scope='module')
def params():
    return load_vehicle_params('default')


@pytest.fixture(scope='module')
def ideal(params):
    """The default car with instantaneous actuators, for closed-form comparisons."""
    return dataclasses.replace(params, throttle_tau_s=0.0, throttle_dead_time_s=0.0,
                               brake_tau_s=0.0, brake_dead_time_s=0.0)


def run(vehicle, seconds, throttle=0.0, brake=0.0):
    states = []
    for _ in range(int(round(seconds / DT))):
        states.append(vehicle.step(DT, throttle, brake))
    return states


def test_default_vehicle_is_the_documented_mid_size_car(params):
    assert params.mass_kg == 1500.0
    assert params.drag_area_m2 == pytest.approx(0.65)
    assert params.rolling_resistance_coeff == pytest.approx(0.010)
    assert params.max_brake_decel == 8.0
    assert (params.throttle_tau_s, params.throttle_dead_time_s) == (0.25, 0.05)
    assert (params.brake_tau_s, params.brake_dead_time_s) == (0.15, 0.03)


def test_coast_down_matches_the_closed_form(ideal):
    # m dv/dt = -(k v^2 + R): v(t) = sqrt(R/k) tan(atan(v0 sqrt(k/R)) - t sqrt(R k)/m)
    m, k = ideal.effective_mass, ideal.drag_coefficient
    r = ideal.rolling_force(0.0)
    v0 = 25.0
    vehicle = LongitudinalVehicle(ideal, s0=0.0, v0=v0)
    vehicle.settle_actuators(0.0, 0.0)
    t_stop = m / math.sqrt(r * k) * math.atan(v0 * math.sqrt(k / r))
    d_stop = m / (2 * k) * math.log(1 + k * v0 ** 2 / r)
    states = run(vehicle, 30.0)
    v30 = math.sqrt(r / k) * math.tan(math.atan(v0 * math.sqrt(k / r)) - 30.0 * math.sqrt(r * k) / m)
    assert states[-1].v == pytest.approx(v30, rel=0.05)
    states += run(vehicle, t_stop + 5.0 - 30.0)
    stopped = next(s.t for s in states if s.v == 0.0)
    assert stopped == pytest.approx(t_stop, rel=0.05)
    assert states[-1].s == pytest.approx(d_stop, rel=0.05)
    assert states[-1].v == 0.0  # and it stays stopped: no creeping, no rolling back


def _full_throttle_time(p, v_end, n=200_001):
    """Exact time to v_end from rest at full throttle: t = integral of m / (F - k v^2 - R)."""
    v = np.linspace(0.0, v_end, n)
    force = np.minimum(p.max_drive_force_n, p.max_drive_power_w / np.maximum(v, 0.5))
    net = force - p.drag_coefficient * v ** 2 - p.rolling_force(0.0)
    return float(np.trapezoid(p.effective_mass / net, v))


def test_full_throttle_acceleration_matches_the_model_integral(ideal):
    vehicle = LongitudinalVehicle(ideal, s0=0.0, v0=0.0)
    states = run(vehicle, 20.0, throttle=100.0)
    for v_mark in (10.0, 100 / 3.6):
        t_sim = next(s.t for s in states if s.v >= v_mark)
        assert t_sim == pytest.approx(_full_throttle_time(ideal, v_mark), rel=0.05), v_mark
    # force-limited part in closed form: t = m / sqrt(A k) atanh(v sqrt(k / A))
    a_net, k, m = ideal.max_drive_force_n - ideal.rolling_force(0.0), ideal.drag_coefficient, \
        ideal.effective_mass
    t10 = m / math.sqrt(a_net * k) * math.atanh(10.0 * math.sqrt(k / a_net))
    assert next(s.t for s in states if s.v >= 10.0) == pytest.approx(t10, rel=0.05)


def test_top_speed_is_where_power_meets_resistance(ideal):
    # P / v = k v^2 + R, solved for the real positive root
    roots = np.roots([ideal.drag_coefficient, 0.0, ideal.rolling_force(0.0),
                      -ideal.max_drive_power_w])
    v_top = max(r.real for r in roots if abs(r.imag) < 1e-9)
    vehicle = LongitudinalVehicle(ideal, s0=0.0, v0=55.0)
    vehicle.settle_actuators(100.0, 0.0)
    assert run(vehicle, 200.0, throttle=100.0)[-1].v == pytest.approx(v_top, rel=0.05)
    assert 55.0 < v_top < 70.0  # ~220 km/h: a plausible mid-size car


def test_actuator_delay_adds_dead_time_plus_lag_to_the_launch(params, ideal):
    with_lag = run(LongitudinalVehicle(params, s0=0.0, v0=0.0), 20.0, throttle=100.0)
    t_sim = next(s.t for s in with_lag if s.v >= 100 / 3.6)
    expected = _full_throttle_time(ideal, 100 / 3.6) + params.throttle_dead_time_s \
        + params.throttle_tau_s
    assert t_sim == pytest.approx(expected, rel=0.05)


def _step_response(params, disturbances, actuator):
    """Acceleration change after a throttle (or brake) step at t = 1 s from 15 m/s cruise."""
    vehicle = LongitudinalVehicle(params, disturbances, s0=0.0, v0=15.0)
    base = vehicle.cruise_throttle()
    run(vehicle, 1.0, throttle=base)
    a0 = vehicle.state.a
    if actuator == 'throttle':
        states = run(vehicle, 3.0, throttle=base + 30.0)
    else:
        states = run(vehicle, 3.0, throttle=base, brake=2.0)
    change = np.array([s.a - a0 for s in states])
    times = np.array([s.t - 1.0 for s in states])
    return times, change / change[-1]


@pytest.mark.parametrize('actuator, dead, tau', [('throttle', 0.05, 0.25), ('brake', 0.03, 0.15)])
def test_step_response_shows_the_configured_dead_time_and_lag(params, actuator, dead, tau):
    times, response = _step_response(params, None, actuator)
    first_move = times[np.argmax(response > 0.01)]
    assert dead - 1e-6 <= first_move <= dead + 2 * DT
    # one time constant after the dead time: 1 - 1/e of the final change
    at_tau = np.interp(dead + tau, times, response)
    assert at_tau == pytest.approx(1 - math.exp(-1), abs=0.06)


def test_disturbances_change_delay_lag_and_gain(params):
    disturbed = Disturbances(extra_delay_s=0.1, throttle_tau_s=0.5)
    times, response = _step_response(params, disturbed, 'throttle')
    first_move = times[np.argmax(response > 0.01)]
    assert 0.15 - 1e-6 <= first_move <= 0.15 + 2 * DT
    assert np.interp(0.15 + 0.5, times, response) == pytest.approx(1 - math.exp(-1), abs=0.06)
    nominal = run(LongitudinalVehicle(params, s0=0.0, v0=0.0), 3.0, throttle=50.0)[-1].v
    stronger = run(LongitudinalVehicle(params, Disturbances(gain_error=0.2), s0=0.0, v0=0.0),
                   3.0, throttle=50.0)[-1].v
    assert stronger > nominal * 1.15


def test_brake_holds_at_standstill_and_never_pushes_backwards(params):
    vehicle = LongitudinalVehicle(params, s0=0.0, v0=3.0)
    states = run(vehicle, 5.0, brake=8.0)
    assert states[-1].v == 0.0
    assert min(s.v for s in states) >= 0.0
    s_stop = states[-1].s
    assert run(vehicle, 5.0, brake=8.0)[-1].s == s_stop


def test_only_a_steep_grade_with_brakes_released_rolls_the_car_back(params):
    hill = dataclasses.replace(params, grade_pct=3.0)
    held = LongitudinalVehicle(hill, s0=0.0, v0=0.0)
    assert run(held, 3.0, brake=1.0)[-1].v == 0.0
    released = LongitudinalVehicle(hill, s0=0.0, v0=0.0)
    rolled = run(released, 3.0)
    assert rolled[-1].v < -0.1 and rolled[-1].s < 0.0
    gentle = LongitudinalVehicle(dataclasses.replace(params, grade_pct=0.5), s0=0.0, v0=0.0)
    assert run(gentle, 3.0)[-1].v == 0.0  # rolling resistance holds a 0.5 % slope


def test_grade_profile_over_distance(params):
    profile = dataclasses.replace(params, grade_profile=((0.0, 0.0), (100.0, 4.0), (200.0, 4.0)))
    assert profile.grade_pct_at(-50.0) == 0.0
    assert profile.grade_pct_at(50.0) == pytest.approx(2.0)
    assert profile.grade_pct_at(500.0) == 4.0
    flat_r = params.resistance_force(10.0, 150.0)
    assert profile.resistance_force(10.0, 150.0) == pytest.approx(
        flat_r + params.mass_kg * params.gravity_m_s2 * math.sin(math.atan(0.04)), rel=1e-3)
    vehicle = LongitudinalVehicle(profile, s0=0.0, v0=10.0)
    throttle = vehicle.cruise_throttle()
    states = run(vehicle, 20.0, throttle=throttle)
    assert states[-1].v < 9.0  # the climb slows a car held at the flat-road pedal


@settings(database=None)
@given(v=st.floats(0.0, 60.0), fraction=st.floats(0.0, 1.0))
def test_throttle_for_force_inverts_throttle_force(v, fraction):
    p = _default()
    force = fraction * p.available_drive_force(v)
    pct = p.throttle_for_force(force, v)
    assert 0.0 <= pct <= 100.0
    assert p.throttle_force(pct, v) == pytest.approx(force, abs=1e-6)


def test_inverse_map_clamps_to_the_pedal_range(params):
    assert params.throttle_for_force(-100.0, 10.0) == 0.0
    assert params.throttle_for_force(1e6, 10.0) == 100.0


def test_bad_vehicle_files_are_refused_with_the_key(params, tmp_path):
    data = dataclasses.asdict(params)
    with pytest.raises(ValueError, match='unknown vehicle keys'):
        vehicle_params_from_mapping({**data, 'wheelbase': 2.8})
    del data['mass_kg']
    with pytest.raises(ValueError, match='missing vehicle keys'):
        vehicle_params_from_mapping(data)
    bad_map = {**dataclasses.asdict(params), 'throttle_map_force_fraction': [0, 0.5, 0.4, 1.0],
               'throttle_map_pct': [0, 30, 60, 100]}
    with pytest.raises(ValueError, match='strictly increasing'):
        vehicle_params_from_mapping(bad_map)
    with pytest.raises(FileNotFoundError):
        load_vehicle_params(tmp_path / 'nope.yaml')
    with pytest.raises(FileNotFoundError):
        load_vehicle_params('no_such_vehicle')


def test_bad_disturbances_are_refused():
    with pytest.raises(ValueError, match='report_drop_prob'):
        Disturbances(report_drop_prob=1.5)
    with pytest.raises(ValueError, match='extra_delay_s'):
        Disturbances(extra_delay_s=-0.1)
    with pytest.raises(ValueError, match='unknown disturbance keys'):
        Disturbances.from_mapping({'delay': 0.1})


_PARAMS = []


def _default():
    if not _PARAMS:
        _PARAMS.append(load_vehicle_params())
    return _PARAMS[0]


def test_every_shipped_vehicle_file_loads_and_cruises():
    from pathlib import Path
    config = Path(__file__).resolve().parents[1] / 'config'
    files = sorted(config.glob('vehicle_*.yaml'))
    assert len(files) >= 2
    for path in files:
        params = load_vehicle_params(path.stem.removeprefix('vehicle_'))
        vehicle = LongitudinalVehicle(params, s0=0.0, v0=10.0)
        states = run(vehicle, 5.0, throttle=vehicle.cruise_throttle())
        assert states[-1].v == pytest.approx(10.0, abs=0.05), path.name
