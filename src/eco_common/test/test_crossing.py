"""When a motion crossed a position: the one definition (eco_common.crossing)."""
from __future__ import annotations

import numpy as np
import pytest
from eco_common.crossing import (
    POSITION_TOLERANCE_M,
    crossing_between,
    crossing_time,
    on,
    reached,
)
from eco_common.trajectory import OdomSample


@pytest.mark.parametrize('v, a', [(5.0, 0.0), (5.0, 1.5), (8.0, -2.0), (0.5, 0.8)])
def test_crossing_between_is_exact_for_constant_acceleration(v, a):
    dt = 0.02
    s0 = -0.6 * v * dt
    before = OdomSample(10.0, s0, v)
    after = OdomSample(10.0 + dt, s0 + v * dt + 0.5 * a * dt * dt, v + a * dt)
    assert after.s > 0.0
    tc = crossing_between(before, after, 0.0)
    # Position at tc from the true motion must be 0.
    tau = tc - before.t
    assert s0 + v * tau + 0.5 * a * tau * tau == pytest.approx(0.0, abs=1e-9)


def test_crossing_between_falls_back_to_position_interpolation_on_inconsistent_samples():
    before, after = OdomSample(1.0, -0.1, 0.0), OdomSample(1.1, 0.1, 0.0)  # speeds say "stopped"
    assert crossing_between(before, after, 0.0) == pytest.approx(1.05)
    assert crossing_between(after, after, 0.0) == after.t  # degenerate: no time elapsed


def test_the_comparison_is_reached_to_the_rounding_tolerance():
    assert reached(160.0, 160.0) and reached(160.0 - 0.5 * POSITION_TOLERANCE_M, 160.0)
    assert not reached(160.0 - 2 * POSITION_TOLERANCE_M, 160.0)
    np.testing.assert_array_equal(reached(np.array([159.0, 160.0, 161.0]), 160.0),
                                  [False, True, True])
    np.testing.assert_array_equal(on(np.array([159.0, 160.0 + 1e-9, 161.0]), 160.0),
                                  [False, True, False])


def test_crossing_time_is_linearly_interpolated():
    assert crossing_time(np.array([0.0, 1.0]), np.array([-1.0, 1.0]), 0.0) == 0.5
    assert crossing_time(np.array([0.0, 1.0, 2.0]), np.array([-3.0, -1.0, 3.0]), 0.0) == 1.25


def test_a_motion_ending_on_x_has_crossed_it_and_one_short_of_it_has_not():
    t = np.array([0.0, 1.0, 2.0])
    assert crossing_time(t, np.array([-3.0, -2.0, 0.0]), 0.0) == 2.0  # a zone end reached
    assert crossing_time(t, np.array([-3.0, -2.0, -1e-3]), 0.0) is None


def test_crossing_time_first_time_when_already_there_none_without_samples():
    assert crossing_time(np.array([0.0, 1.0, 2.0]), np.array([1.0, 2.0, 3.0]), 0.0) == 0.0
    assert crossing_time(np.array([]), np.array([]), 0.0) is None


def test_a_stop_on_the_line_crosses_when_it_leaves_not_when_it_arrives():
    """A stop-and-go plan lands on the stop line (to rounding) on red and leaves on green:
    the crossing is the first sample past the line, whichever side rounding put it on."""
    t = np.arange(0.0, 10.01, 1.0)
    for on_line in (160.0, 160.0 - 1e-12, 160.0 + 1e-9):
        s = np.array([150.0, 155.0, 158.0, on_line, on_line, on_line, on_line, 161.0,
                      165.0, 170.0, 175.0])
        assert crossing_time(t, s, 160.0) == 7.0, on_line
        assert crossing_time(t[:6], s[:6], 160.0) is None  # still standing there: never
    # a plan that starts standing on the line (the vehicle waits there) likewise
    assert crossing_time(t[:4], np.array([160.0, 160.0, 160.5, 162.0]), 160.0) == 2.0


def test_a_plan_ending_stopped_on_the_line_has_not_crossed_it():
    """Known speeds tell a stop at the end of the samples from a pass through x."""
    t = np.array([0.0, 1.0, 2.0])
    s = np.array([158.0, 159.7, 160.0 - 1e-11])
    assert crossing_time(t, s, 160.0, np.array([2.0, 0.5, 0.0])) is None
    assert 1.0 < crossing_time(t, s, 160.0, np.array([2.0, 0.5, 0.2])) <= 2.0  # moving on
    assert crossing_time(t, s, 160.0) == pytest.approx(2.0)  # positions alone: reached


def test_passing_through_x_exactly_at_a_sample_is_that_sample():
    t = np.array([0.0, 1.0, 2.0])
    assert crossing_time(t, np.array([150.0, 160.0, 170.0]), 160.0) == 1.0


def test_crossing_time_with_speeds_is_exact_for_constant_acceleration():
    a, v0, dt = 1.5, 5.0, 0.02
    t = 10.0 + dt * np.arange(6)
    tau = t - t[0]
    s = -0.1 + v0 * tau + 0.5 * a * tau ** 2
    tc = crossing_time(t, s, 0.0, v0 + a * tau)
    k = tc - t[0]
    assert -0.1 + v0 * k + 0.5 * a * k * k == pytest.approx(0.0, abs=1e-12)
    # linear interpolation is close but not exact on a curved motion
    assert crossing_time(t, s, 0.0) != pytest.approx(tc, abs=1e-9)
