"""The tracker on the PACMod 3 profile against the emulated PACMod ECU, in simulated time.

Every frame goes through the real codec of the profile's DBC; the same rig runs the
bench profile (eco_dbw) for comparison. The safety cases a commercial DBW kit must pass:
tracker silence, driver override, garbage on the command IDs; the encoding checks: every
frame the tracker sends decodes with the DBC (cantools), byte layouts against hand-computed
frames, a candump log of the run decodes with cantools.
"""
from __future__ import annotations

import random

import can
import cantools
import numpy as np
import pytest
from dbw_can_bridge.codec import CounterCheck, Decoded
from dbw_can_bridge.ecu import EcuCore
from dbw_can_bridge.profiles import load_profile
from dbw_can_bridge.protocol import EcuState, Reason
from dbw_can_bridge.vehicle_model import Disturbances, load_vehicle_params
from eco_control_pkg.closed_loop import ReissuedPlan
from eco_control_pkg.controller import Mode
from eco_control_pkg.parameters import load_tracker_yaml, make_tracker_core
from eco_control_pkg.reference_plans import synthetic_eco_plan
from eco_control_pkg.tracker import CanStateEstimate

PARAMS = load_vehicle_params('default')
TICK = 0.01


class EngageAtZero:
    def __init__(self):
        self.inner = ReissuedPlan(lambda state: synthetic_eco_plan())
        self.t0 = None

    def __call__(self, now, state):
        if self.t0 is None and state.s >= 0.0:
            self.t0 = now
        return self.inner(now, state, self.t0)


class ProfileRig:
    """EcuCore emulating `profile` + the TrackerCore the node builds, 10 ms ticks; the
    tracker steps at the profile-capped control rate."""

    def __init__(self, profile: str, seed: int = 0):
        values = {**load_tracker_yaml(), 'dbw_profile': profile}
        self.tracker = make_tracker_core(values)
        self.profile = self.tracker.frames.profile
        self.codec = self.tracker.frames.codec
        self.ecu = EcuCore(PARAMS, disturbances=Disturbances(seed=seed), codec=self.codec,
                           profile=self.profile)
        self.estimate = CanStateEstimate(self.profile)
        self.check = CounterCheck()
        self.plan = EngageAtZero()
        self.period = max(1.0 / values['control_rate_hz'], self.profile.command_period_s)
        self.next_step = 0.0
        self.now = 0.0
        self.silent = False
        self.sent: list[can.Message] = []
        self.log: list[tuple[float, float, float, float, Mode, str]] = []
        self.inject = None  # callable(now) -> frames to put on the bus this tick

    def run(self, seconds: float):
        for _ in range(int(round(seconds / TICK))):
            self.now = round(self.now + TICK, 6)
            for report in self.ecu.step(self.now):
                frame = self.codec.decode(report, self.check, self.now)
                assert isinstance(frame, Decoded), frame
                state = self.estimate.on_frame(frame, self.now)
                if state is not None:
                    self.tracker.on_state(state)
                if frame.name not in self.estimate.frames:
                    self.tracker.on_report(frame, self.now)
            if self.inject is not None:
                for msg in self.inject(self.now):
                    self.ecu.on_frame(msg, self.now)
            if self.now >= self.next_step - 1e-9:
                self.next_step += self.period
                if self.tracker.state is not None:
                    plan = self.plan(self.now, self.tracker.state)
                    if plan is not None:
                        self.tracker.on_plan(plan)
                result = self.tracker.tick(self.now)
                if not self.silent:
                    for msg in result.frames:
                        self.ecu.on_frame(msg, self.now)
                        self.tracker.frames.commit(msg)
                        self.sent.append(msg)
                out = result.output
                st = self.ecu.vehicle_state
                self.log.append((self.now, st.s, st.v, out.s_ref, out.mode, out.error))

    def engaged_at(self) -> float:
        return next(t for t, *_rest, mode, _e in self.log if mode is not Mode.ENGAGING
                    and mode is not Mode.WAIT_ECU)

    def rmse(self) -> float:
        rows = [(s, s_ref) for t, s, _v, s_ref, mode, _e in self.log
                if mode is Mode.TRACKING and np.isfinite(s_ref)]
        e = np.array([s - r for s, r in rows])
        return float(np.sqrt(np.mean(e ** 2)))


def test_pacmod_closed_loop_engages_and_tracks_like_the_bench_profile():
    figures = {}
    for profile in ('eco_dbw', 'pacmod3'):
        rig = ProfileRig(profile)
        rig.run(30.0)
        modes = {row[4] for row in rig.log}
        assert Mode.TRACKING in modes and Mode.FAULT not in modes, (profile, rig.log[-1])
        assert rig.ecu.state is EcuState.ACTIVE
        assert rig.ecu.counts.timeouts == 0 and rig.ecu.counts.rx_invalid == 0
        figures[profile] = rig.rmse()
    print('position RMSE while tracking:', figures)
    assert figures['eco_dbw'] < 0.3
    assert figures['pacmod3'] < max(0.3, 1.5 * figures['eco_dbw'])


def test_pacmod_tracker_sends_30_hz_frames_that_decode_with_the_dbc(tmp_path):
    rig = ProfileRig('pacmod3')
    rig.run(8.0)
    db = cantools.database.load_file(str(rig.profile.dbc_path()), strict=True)
    names = set()
    for msg in rig.sent:
        decoded = db.decode_message(msg.arbitration_id, msg.data, decode_choices=False)
        names.add(db.get_message_by_frame_id(msg.arbitration_id).name)
        assert set(decoded) <= {'ENABLE', 'IGNORE_OVERRIDES', 'CLEAR_OVERRIDE', 'ACCEL_CMD',
                                'BRAKE_CMD', 'CLEAR_FAULTS'}
    assert names == {'ACCEL_CMD', 'BRAKE_CMD'}
    accel = [m for m in rig.sent if m.arbitration_id == 0x100]
    assert len(accel) == pytest.approx(8.0 * 30, rel=0.05)
    # a candump-format log of the run (the recorder's can.log format) decodes too
    path = tmp_path / 'can.log'
    with can.CanutilsLogWriter(str(path), channel='can0') as writer:
        for i, msg in enumerate(rig.sent):
            msg.timestamp = 1.0 + i * 0.001
            writer.on_message_received(msg)
    read = list(can.LogReader(str(path)))
    assert len(read) == len(rig.sent)
    for msg in read:
        db.decode_message(msg.arbitration_id, msg.data)


def test_pacmod_frames_match_hand_computed_bytes():
    profile = load_profile('pacmod3')
    codec = profile.codec()
    commander = profile.commander(codec)
    from dbw_can_bridge.profile_api import CommandIntent
    from dbw_can_bridge.protocol import Request
    accel, brake = commander.frames(CommandIntent(25.0, 4.0, enable=True))
    # ENABLE is bit 0 of byte 0; the pedal fraction is big-endian in bytes 1-2, 0.001/bit
    assert accel.arbitration_id == 0x100 and accel.data.hex() == '0100fa0000000000'  # 250
    assert brake.arbitration_id == 0x104 and brake.data.hex() == '0101f40000000000'  # 4/8=500
    frames = commander.frames(CommandIntent(0.0, 0.0, enable=False, engaging=True,
                                            request=Request.ENABLE, clear=True))
    assert [m.data.hex() for m in frames] == ['0100000000000000', '0100000000000000',
                                              '0100000000000000']
    assert frames[2].arbitration_id == 0x80  # GLOBAL_CMD CLEAR_FAULTS
    speed = codec.encode('VEHICLE_SPEED_RPT', {'VEHICLE_SPEED': 10.0, 'VEHICLE_SPEED_VALID': 1})
    assert speed.arbitration_id == 0x400 and speed.data.hex() == '03e8010000000000'
    back = codec.encode('VEHICLE_SPEED_RPT', {'VEHICLE_SPEED': -1.5, 'VEHICLE_SPEED_VALID': 1})
    assert back.data[:2].hex() == 'ff6a'  # -150, two's complement
    glob = codec.encode('GLOBAL_RPT', {'PACMOD_SYSTEM_ENABLED': 1,
                                       'PACMOD_SYSTEM_OVERRIDE_ACTIVE': 1,
                                       'USR_CAN_READ_ERRORS': 258})
    assert glob.arbitration_id == 0x10 and glob.data.hex() == '0300000000000102'


def test_steering_frames_are_recognised_and_never_misread():
    profile = load_profile('pacmod3')
    codec = profile.codec()
    interp = profile.interpreter()
    steering = codec.encode('STEERING_RPT', {'ENABLED': 1, 'MANUAL_INPUT': 1.2,
                                             'OUTPUT_VALUE': 1.2})
    got = codec.decode(steering)
    assert got.name == 'STEERING_RPT' and got.signals['MANUAL_INPUT'] == pytest.approx(1.2)
    assert interp.on_frame(got, 1.0, 1.0) is None and interp.status() is None
    assert interp.actuators().pedal_cmd == 0.0
    ecu = EcuCore(PARAMS, codec=codec, profile=profile)
    cmd = codec.encode('STEERING_CMD', {'ENABLE': 1, 'POSITION': 0.5})
    assert ecu.on_frame(cmd, 0.0).name == 'STEERING_CMD'
    assert ecu.state is EcuState.MANUAL and ecu.throttle_command.value == 0.0


def test_tracker_silence_disengages_the_pacmod_ecu_within_its_timeout():
    rig = ProfileRig('pacmod3')
    rig.run(6.0)
    assert rig.ecu.state is EcuState.ACTIVE
    last = rig.now
    rig.silent = True
    while rig.ecu.state is EcuState.ACTIVE:
        rig.run(TICK)
    assert rig.now - last <= rig.profile.command_timeout_s + rig.period + TICK
    assert rig.ecu.reason is Reason.TIMEOUT and rig.ecu.safe_stop
    rig.run(0.2)
    status = rig.tracker.interpreter.status()
    assert status.state is EcuState.MANUAL and status.reason is Reason.TIMEOUT


def test_driver_override_makes_the_tracker_yield_with_its_cause():
    rig = ProfileRig('pacmod3')
    rig.run(6.0)
    rig.ecu.set_override(True)  # the driver presses a pedal
    rig.run(0.5)
    t, _s, _v, _r, mode, error = rig.log[-1]
    assert mode is Mode.FAULT and 'OVERRIDE' in error, rig.log[-1]
    assert rig.ecu.state is EcuState.MANUAL
    last_accel = [m for m in rig.sent if m.arbitration_id == 0x100][-1]
    assert last_accel.data[0] & 0x01 == 0  # the tracker sends ENABLE=0: it never re-engages


def test_garbage_on_the_pacmod_command_ids_leaves_the_speed_unchanged():
    clean, attacked = ProfileRig('pacmod3'), ProfileRig('pacmod3')
    rng = random.Random(15)

    def garbage(_now):
        fid = rng.choice((0x80, 0x100, 0x104, 0x12C))
        data = bytes(rng.getrandbits(8) for _ in range(rng.choice((8, 8, 8, 3))))
        return [can.Message(arbitration_id=fid, data=data, is_extended_id=False)]

    attacked.inject = garbage
    clean.run(20.0)
    attacked.run(20.0)
    v_clean = np.array([row[2] for row in clean.log])
    v_attacked = np.array([row[2] for row in attacked.log])
    assert attacked.ecu.counts.rx_invalid > 1500  # counted (USR_CAN_READ_ERRORS)
    assert np.max(np.abs(v_clean - v_attacked)) == 0.0
    assert attacked.ecu.state is EcuState.ACTIVE


def test_after_a_timeout_the_pacmod_reports_state_what_the_ecu_applies():
    """ACCEL_RPT / BRAKE_RPT COMMANDED_VALUE is the command in force (ecu.applied_command),
    not the last one asked: after the disengage the throttle is cut and the safe stop
    brakes, whatever the silent tracker last sent."""
    rig = ProfileRig('pacmod3')
    rig.run(6.0)
    rig.silent = True
    while rig.ecu.state is EcuState.ACTIVE:
        rig.run(TICK)
    rig.run(0.5)
    assert rig.ecu.safe_stop
    reported = rig.tracker.interpreter.actuators()
    assert reported.pedal_cmd == 0.0
    assert reported.decel_cmd == pytest.approx(rig.ecu.brake_request, abs=0.02)
    assert reported.decel_cmd > 1.0 > rig.ecu.brake_command.value  # not what was asked
