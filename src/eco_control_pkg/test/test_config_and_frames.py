"""config/tracker.yaml reaches the core; command frames and the CAN state.

(That tracker.yaml is what the ParamSpecs generate: tests/test_param_files.py.)
"""
from __future__ import annotations

from dbw_can_bridge.codec import CounterCheck, DbwCodec, Decoded
from dbw_can_bridge.protocol import SPEED_INVALID, Request
from eco_control_pkg.frames import CommandFrames
from eco_control_pkg.parameters import (
    controller_config,
    load_tracker_yaml,
)
from eco_control_pkg.tracker import CanStateEstimate

CODEC = DbwCodec()


def test_yaml_values_reach_the_controller_config():
    cfg = controller_config(load_tracker_yaml())
    assert cfg.control_period_s == 0.02 and cfg.safety.plan_timeout_s == 0.5
    assert cfg.safety.tracking_error_limit_m == 3.0 and cfg.safety.stop_line == 160.0
    assert cfg.entry_speed == 5.0 and cfg.engage_s == 0.0


def test_command_frames_carry_consecutive_counters_that_the_ecu_check_accepts():
    frames = CommandFrames(CODEC)
    check = CounterCheck()
    for i in range(40):
        pedal = frames.pedals(12.5, 0.0, enable=True)
        for msg in (pedal.throttle, pedal.brake):
            decoded = CODEC.decode(msg, check, now=i * 0.02)
            assert isinstance(decoded, Decoded), decoded
            frames.commit(msg)
        assert decoded.counter == i  # the 16-bit freshness value: no wrap at 16
    assert CODEC.decode(frames.pedals(0, 0, False).throttle).signals['ENABLE'] == 0


def test_an_unsent_frame_does_not_consume_a_counter_and_echoes_do_not_rewind():
    frames = CommandFrames(CODEC)
    first = frames.system(Request.ENABLE)
    again = frames.system(Request.ENABLE)  # the first was never committed (send failed)
    assert CODEC.decode(first).counter == CODEC.decode(again).counter == 0
    frames.commit(again)
    later = frames.system(Request.NONE)
    frames.commit(later)
    # Our frame 0 echoed back late, after frame 1 went out: recognised, so not "foreign".
    assert frames.is_own_echo(again) and frames.is_own_echo(later)
    foreign = CODEC.encode('SYSTEM_CMD', {'REQUEST': int(Request.ENABLE)}, 7)
    assert not frames.is_own_echo(foreign)
    frames.observe_foreign('SYSTEM_CMD', 7)  # the bridge's enable service sent one
    assert frames.counters['SYSTEM_CMD'].value == 8


def test_can_state_extrapolates_position_and_ignores_an_invalid_speed():
    est = CanStateEstimate()
    odo = CODEC.decode(CODEC.encode('ODOMETRY', {'DISTANCE': 10.0}, 0))
    state = CODEC.decode(CODEC.encode('VEHICLE_STATE', {'SPEED': 5.0, 'ACCEL': 0.5}, 0))
    assert est.on_frame(state, 0.0) is None  # no position yet
    est.on_frame(odo, 1.0)
    got = est.on_frame(state, 1.01)
    assert got.s == 10.0 + 5.0 * 0.01 and got.v == 5.0 and got.a == 0.5 and got.stamp == 1.01
    invalid = CODEC.decode(CODEC.encode('VEHICLE_STATE', {'SPEED': SPEED_INVALID}, 1))
    assert est.on_frame(invalid, 1.02) is None and est.state is got
