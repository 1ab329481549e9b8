"""The lifecycle: t0, the red-light check at control rate, the end condition."""
from __future__ import annotations

import numpy as np
from eco_bringup.card import parse_card
from eco_bringup.lifecycle import Lifecycle

START = 1000.0  # ROS time when the monitor starts; the vehicle starts at s = -10 m


def _drive(card_data: dict, speed_profile, dt: float = 0.02, until_s: float = 200.0):
    """Feed the lifecycle a drive: speed_profile(t_rel) -> v, starting at s = -10."""
    card = parse_card({'name': 'x', **card_data})
    life = Lifecycle.from_card(card, START)
    t, s = START, -10.0
    while s < until_s and t < START + 300:
        v = speed_profile(t - START)
        life.on_state(t, s, v)
        s += v * dt
        t += dt
    return life


def test_t0_is_the_zero_crossing():
    life = _drive({}, lambda t: 5.0, until_s=1.0)
    assert abs(life.t0 - (START + 2.0)) < 0.03


def test_crossing_on_green_is_no_violation():
    # 5 m/s to s = 140 m (t0 + 28 s), then 2.5 m/s: the line comes at t0 + 36 s.
    def profile(t):
        return 5.0 if t < 30.0 else 2.5
    life = _drive({}, profile)
    assert life.crossing_state == 'green', life.crossing_time - life.t0
    assert abs(life.crossing_margin_s - (36.0 - 34.8)) < 0.05
    assert life.violation is None
    assert life.ended


def test_crossing_on_red_is_a_violation_at_control_rate():
    life = _drive({}, lambda t: 5.0)  # a steady 5 m/s reaches the line 2.8 s before green
    assert life.violation is not None
    assert life.violation.state == 'red'
    assert abs((life.crossing_time - life.t0) - 32.0) < 0.05
    assert abs(life.violation.margin_s + 2.8) < 0.05  # the 2.8 s of METHOD.md
    assert 'red-light violation' in life.violation.describe(life.t0)


def test_red_extension_revealed_on_arrival_counts():
    # Crossing at t0 + 36 s is green in scenario 1 but red when the red is extended by 6 s.
    def profile(t):
        return 5.0 if t < 30.0 else 2.5
    base = _drive({}, profile)
    extended = _drive({'scenario': {'red_extension': {'seconds': 6.0}}}, profile)
    assert base.violation is None
    assert extended.truth.extension_fired
    assert extended.violation is not None and extended.violation.state == 'red'


def test_end_condition_and_no_end_for_soak():
    life = _drive({}, lambda t: 12.0, until_s=191.0)
    assert life.ended
    soak = _drive({'run': {'limits': {'end_on_exit': False}}}, lambda t: 12.0, until_s=191.0)
    assert not soak.ended


def test_crossing_time_is_interpolated_between_samples():
    card = parse_card({'name': 'x'})
    life = Lifecycle.from_card(card, START)
    for t, s in zip(np.arange(0, 3, 0.5), np.arange(-10, 5, 2.5), strict=False):
        life.on_state(START + t, s, 5.0)
    assert abs(life.t0 - (START + 2.0)) < 1e-6
