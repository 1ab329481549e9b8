"""The tracker's safety envelope (eco_control_pkg.envelope), as a pure core: the speed
governor, the stop-line guard's two safe sets, the dilemma zone, and the envelope inside
the controller against plans that would break it."""
import math

import pytest
from eco_control_pkg.envelope import (
    EnvelopeConfig,
    EnvelopeResult,
    Intervention,
    StopLineGuard,
    apply_envelope,
    speed_cap,
    time_envelope_accel,
)

CFG = EnvelopeConfig(v_max=11.0, governor_time_s=1.5, stop_line=160.0, guard_decel=2.5,
                     guard_max_decel=4.0, guard_margin_m=1.0, guard_delay_s=0.3)


def envelope(a_cmd, now, s, v, red_until, cfg=CFG, guard=None):
    return apply_envelope(a_cmd, now, s, v, red_until, cfg, guard or StopLineGuard(cfg))


def test_the_governor_caps_the_command_on_the_approach_to_v_max():
    assert speed_cap(10.0, CFG) == pytest.approx(1.0 / 1.5)
    out = envelope(2.0, 0.0, 0.0, 10.0, None)
    assert out.a_cmd == pytest.approx(1.0 / 1.5)
    assert out.intervention is Intervention.SPEED
    # above v_max the cap is a deceleration, whatever the plan asks
    out = envelope(3.0, 0.0, 0.0, 12.0, None)
    assert out.a_cmd == pytest.approx(-1.0 / 1.5)
    # a command under the cap passes untouched
    out = envelope(0.2, 0.0, 0.0, 5.0, None)
    assert out == type(out)(0.2, Intervention.NONE)


def test_no_red_no_guard():
    guard = StopLineGuard(CFG)
    assert guard.step(0.0, 150.0, 10.0, None, 1.0) == (math.inf, Intervention.NONE)
    # a red that already ended, or a vehicle past the line, is nothing to guard
    assert guard.step(10.0, 150.0, 10.0, 9.0, 1.0) == (math.inf, Intervention.NONE)
    assert guard.step(0.0, 160.5, 10.0, 9.0, 1.0) == (math.inf, Intervention.NONE)


def test_an_arrival_after_the_red_is_left_to_the_plan():
    # 100 m out at 10 m/s: 10 s to the line, the red ends in 5 s.
    cap, why = StopLineGuard(CFG).step(0.0, 60.0, 10.0, 5.0, 0.0)
    assert why is Intervention.NONE
    # The cap is the looser of the two safe sets' caps: here the braking envelope's.
    d, r = 100.0 - 10.0 * 0.3, 5.0 - 0.3
    a_time = 2 * (d - 10.0 * r) / r ** 2
    assert a_time == pytest.approx(time_envelope_accel(d, 10.0, r))
    a_stop = (math.sqrt(2 * 2.5 * (100.0 - 1.0 - 3.0)) - 10.0) / 1.5
    assert cap == pytest.approx(max(a_time, a_stop))
    # a plan that accelerates to arrive 0.3 s after the end is not touched (100 m at
    # 8 m/s, the red ends in 11 s)
    d, r = 100.0 - 8.0 * 0.3, 11.0 - 0.3
    a_plan = time_envelope_accel(d, 8.0, r + 0.3)
    assert 0 < a_plan < time_envelope_accel(d, 8.0, r)
    assert apply_envelope(a_plan, 0.0, 60.0, 8.0, 11.0, CFG, StopLineGuard(CFG)) == \
        EnvelopeResult(a_plan, Intervention.NONE)


def test_the_time_envelope_kinematics():
    assert time_envelope_accel(20.0, 10.0, 2.0) == pytest.approx(0.0)    # exactly on time
    assert time_envelope_accel(20.0, 5.0, 2.0) == pytest.approx(5.0)     # it may speed up
    assert time_envelope_accel(15.0, 10.0, 2.0) == pytest.approx(-2.5)   # it must slow down
    assert time_envelope_accel(5.0, 10.0, 2.0) == -math.inf   # it would stop short first
    assert time_envelope_accel(0.0, 1.0, 2.0) == -math.inf    # at the line already


def test_a_vehicle_that_would_arrive_on_red_is_kept_able_to_stop():
    # 30 m out at 8 m/s, red for 20 s more: inside the braking envelope, no braking yet,
    # but no acceleration that would take it out of the envelope
    guard = StopLineGuard(CFG)
    cap, why = guard.step(0.0, 130.0, 8.0, 20.0)
    room = 30.0 - 1.0 - 8.0 * 0.3
    assert why is Intervention.NONE
    assert cap == pytest.approx((math.sqrt(2 * 2.5 * room) - 8.0) / 1.5)
    # 12 m out at 8 m/s: outside it, it brakes onto the line (needs 8²/(2·8.6) m/s²)
    cap, why = guard.step(0.0, 148.0, 8.0, 20.0)
    assert why is Intervention.STOP_LINE
    assert cap == pytest.approx(-64.0 / (2 * (12.0 - 1.0 - 2.4)))
    out = apply_envelope(0.5, 0.0, 148.0, 8.0, 20.0, CFG, guard)
    assert out.intervention is Intervention.STOP_LINE and out.a_cmd == pytest.approx(cap)


def test_the_dilemma_zone_goes_on_and_is_latched_for_that_red():
    guard = StopLineGuard(CFG)
    # 6 m out at 10 m/s with 5 s of red left: stopping needs 10²/(2·2) = 25 m/s²
    cap, why = guard.step(0.0, 154.0, 10.0, 5.0, 0.0)
    assert (cap, why) == (math.inf, Intervention.DILEMMA)
    # back inside a safe set (slow, able to stop) the guard only caps the command ...
    assert guard.step(0.1, 155.0, 3.0, 5.0, 0.0)[1] is Intervention.NONE
    # ... and outside it again, for the same red, the verdict stands: it goes on
    assert guard.step(0.15, 155.0, 6.0, 5.0, 0.0)[1] is Intervention.DILEMMA
    out = apply_envelope(3.0, 0.2, 155.5, 10.5, 5.0, CFG, guard)
    assert out.intervention is Intervention.DILEMMA
    assert out.a_cmd == pytest.approx(speed_cap(10.5, CFG))   # still under the governor
    # a new (later) red is judged afresh: inside the envelope again, it is not a dilemma
    assert guard.step(0.3, 100.0, 5.0, 30.0, 0.0)[1] is Intervention.NONE


def test_a_vehicle_outside_that_can_still_stop_brakes_and_never_releases_into_a_dilemma():
    guard = StopLineGuard(CFG)
    # 25 m out at 11 m/s: outside the 2.5 m/s² envelope, stopping needs 11²/(2·20.7)
    cap, why = guard.step(0.0, 135.0, 11.0, 30.0, 0.0)
    assert why is Intervention.STOP_LINE and -4.0 <= cap < -2.5
    # later, a delayed actuator left it faster than a 4 m/s² stop allows: it brakes at
    # guard_max_decel, it does not give up (the dilemma is judged once per red)
    cap, why = guard.step(1.0, 150.0, 10.0, 30.0, 0.0)
    assert (cap, why) == (-4.0, Intervention.STOP_LINE)


def test_a_measured_acceleration_is_carried_over_the_response_time():
    # 6 m before the line, creeping at 1.2 m/s, the red ends in 4 s, the actuator responds
    # in 2.8 s: at constant speed it reaches the line after the end, nothing to do
    slow = EnvelopeConfig(guard_delay_s=2.8)
    cap, why = StopLineGuard(slow).step(0.0, 154.0, 1.2, 4.0, 0.0)
    assert why is Intervention.NONE and cap > 0
    # a throttle still in the pipe (0.3 m/s² measured) would bring it in on red: the guard
    # asks for the deceleration that arrives at the red's end
    cap, why = StopLineGuard(slow).step(0.0, 154.0, 1.2, 4.0, 0.3)
    v_lag, s_lag = 1.2 + 0.3 * 2.8, 1.2 * 2.8 + 0.5 * 0.3 * 2.8 ** 2
    assert cap == pytest.approx(time_envelope_accel(6.0 - s_lag, v_lag, 4.0 - 2.8)) and cap < 0
    out = apply_envelope(0.5, 0.0, 154.0, 1.2, 4.0, slow, StopLineGuard(slow), a_now=0.3)
    assert out.intervention is Intervention.STOP_LINE and out.a_cmd == pytest.approx(cap)
    # a measured deceleration is not relied on: it counts as zero
    assert StopLineGuard(slow).step(0.0, 154.0, 1.2, 4.0, -3.0) == \
        StopLineGuard(slow).step(0.0, 154.0, 1.2, 4.0, 0.0)
