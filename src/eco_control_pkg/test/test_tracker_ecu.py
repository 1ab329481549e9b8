"""TrackerCore against the real EcuCore in simulated time, over real encoded frames.

No sockets: every frame the tracker builds goes through the real codec into the ECU's
on_frame, and every report the ECU emits is decoded and fed back, at the real rates.
"""
from __future__ import annotations

from dataclasses import replace

import can
import numpy as np
import pytest
from dbw_can_bridge.codec import CounterCheck, DbwCodec, Decoded
from dbw_can_bridge.ecu import EcuCore
from dbw_can_bridge.profiles import load_profile
from dbw_can_bridge.protocol import EcuState, Reason, Request
from dbw_can_bridge.vehicle_model import load_vehicle_params
from eco_control_pkg.closed_loop import ReissuedPlan
from eco_control_pkg.controller import Mode
from eco_control_pkg.frames import CommandFrames
from eco_control_pkg.handshake import EnableHandshake, Phase
from eco_control_pkg.parameters import load_tracker_yaml, make_controller
from eco_control_pkg.reference_plans import synthetic_eco_plan
from eco_control_pkg.tracker import CanStateEstimate, TrackerCore

CODEC = DbwCodec()
PROFILE = load_profile('eco_dbw')
PARAMS = load_vehicle_params('default')
DT = 0.02


class Rig:
    """ECU core + tracker core, stepped in 10 ms ticks of simulated time."""

    def __init__(self, plan_source=None):
        self.ecu = EcuCore(PARAMS, codec=CODEC, profile=PROFILE)
        values = load_tracker_yaml()
        self.tracker = TrackerCore(make_controller(values), CommandFrames(CODEC),
                                   EnableHandshake(system_period_s=0.1, enable_retry_s=0.5))
        self.estimate = CanStateEstimate()
        self.report_check = CounterCheck()
        self.plan_source = plan_source
        self.now = 0.0
        self.sent = 0
        self.drop_commands = False
        self.log: list[tuple[float, float, float, Mode]] = []
        self.report_rejections = 0
        self.system_requests: list[tuple[float, int]] = []

    def deliver(self, msgs):
        for msg in msgs:
            result = self.ecu.on_frame(msg, self.now)
            if isinstance(result, Decoded) and result.name == 'SYSTEM_CMD':
                self.system_requests.append((self.now, int(result.signals['REQUEST'])))
            self.tracker.frames.commit(msg)
            self.sent += 1

    def run(self, seconds: float):
        for _ in range(int(round(seconds / 0.01))):
            self.now = round(self.now + 0.01, 6)
            for report in self.ecu.step(self.now):
                frame = CODEC.decode(report, self.report_check, self.now)
                if not isinstance(frame, Decoded):
                    self.report_rejections += 1
                    continue
                self.tracker.on_report(frame, self.now)
                state = self.estimate.on_frame(frame, self.now)
                if state is not None:
                    self.tracker.on_state(state)
            if round(self.now / 0.01) % 2 == 0:  # 50 Hz control
                if self.plan_source is not None and self.tracker.state is not None:
                    plan = self.plan_source(self.now, self.tracker.state, None)
                    if plan is not None:
                        self.tracker.on_plan(plan)
                result = self.tracker.tick(self.now)
                if not self.drop_commands:
                    self.deliver(result.frames)
                st = self.ecu.vehicle_state
                self.log.append((self.now, st.s, st.v, result.output.mode))

    def assert_no_rejections(self):
        c = self.ecu.counts
        assert (c.rx_bad_crc, c.rx_bad_counter, c.rx_invalid, c.timeouts,
                c.enable_rejections) == (0, 0, 0, 0, 0)
        assert self.report_rejections == 0


class EngageAtZero:
    """The reference plan, issued from the first control step at which s >= 0."""

    def __init__(self):
        self.inner = ReissuedPlan(lambda state: synthetic_eco_plan())
        self.t0 = None

    def __call__(self, now, state, _):
        if self.t0 is None and state.s >= 0.0:
            self.t0 = now
        return self.inner(now, state, self.t0)


def test_handshake_engages_and_tracks_without_any_rejection():
    source = EngageAtZero()
    rig = Rig(source)
    rig.run(1.0)
    assert rig.ecu.state is EcuState.ACTIVE
    assert rig.tracker.handshake.phase is Phase.ACTIVE
    rig.run(40.0)
    rig.assert_no_rejections()
    assert rig.ecu.state is EcuState.ACTIVE
    modes = [m for *_, m in rig.log]
    assert Mode.HOLD_ENTRY_SPEED in modes and modes[-1] is Mode.TRACKING
    t = np.array([x[0] for x in rig.log])
    s = np.array([x[1] for x in rig.log])
    plan = source.inner.plan
    window = t >= source.t0 + 1.0
    err = s[window] - np.interp(t[window], plan.t, plan.s)
    assert np.sqrt(np.mean(err ** 2)) < 0.3
    # Shutdown: neutral pedals and a disable take the ECU out of ACTIVE.
    rig.deliver(rig.tracker.shutdown_frames())
    assert rig.ecu.state is EcuState.READY and rig.ecu.reason is Reason.DISABLE_CMD
    rig.assert_no_rejections()


def test_fault_is_cleared_then_enabled_separately():
    rig = Rig()
    bad = CODEC.encode('THROTTLE_CMD', {'PEDAL_CMD': 0.0}, 0)
    corrupt = can.Message(arbitration_id=bad.arbitration_id, is_extended_id=False,
                          data=bytes(bad.data[:7]) + bytes([bad.data[7] ^ 0xFF]))
    for _ in range(3):
        rig.ecu.on_frame(corrupt, 0.0)
    assert rig.ecu.state is EcuState.FAULT
    rig.run(2.5)
    assert rig.ecu.state is EcuState.ACTIVE
    assert rig.tracker.handshake.phase is Phase.ACTIVE


def test_command_loss_disengages_and_the_tracker_reports_fault_and_disables():
    rig = Rig(EngageAtZero())
    rig.run(3.0)
    assert rig.ecu.state is EcuState.ACTIVE
    rig.drop_commands = True
    rig.run(0.3)
    assert rig.ecu.state is EcuState.READY and rig.ecu.reason is Reason.TIMEOUT
    rig.drop_commands = False
    rig.run(0.5)
    assert rig.tracker.handshake.phase is Phase.DISENGAGED
    assert rig.log[-1][3] is Mode.FAULT
    disables = [t for t, req in rig.system_requests if req == Request.DISABLE]
    assert disables and disables[0] > 3.0  # our disable goes out after the timeout
    assert rig.ecu.state is EcuState.READY  # and no automatic re-engagement


def test_plan_loss_stops_the_vehicle_through_the_ecu():
    source = EngageAtZero()
    rig = Rig(source)
    rig.run(6.0)
    assert rig.log[-1][3] is Mode.TRACKING
    rig.plan_source = None  # the planner dies
    rig.run(6.0)
    assert rig.log[-1][2] == pytest.approx(0.0, abs=0.01)
    modes = [m for *_, m in rig.log]
    assert Mode.EMERGENCY_STOP in modes
    rig.assert_no_rejections()


def test_no_plan_ever_still_stops_after_engage_s():
    rig = Rig()
    rig.run(10.0)
    assert rig.log[-1][3] is Mode.EMERGENCY_STOP
    assert rig.log[-1][2] == pytest.approx(0.0, abs=0.01)
    # Entry speed held for plan_timeout_s after s = 0 (2.5 m at 5 m/s), then the emergency
    # stop: 5 m/s at 3 m/s² is 4.2 m, plus the actuator delays.
    assert 6.0 < rig.log[-1][1] < 9.5
    rig.assert_no_rejections()


def test_replace_keeps_plans_ordered():
    rig = Rig()
    newer = replace(synthetic_eco_plan(), stamp=5.0)
    older = replace(synthetic_eco_plan(), stamp=4.0)
    rig.tracker.on_plan(newer)
    rig.tracker.on_plan(older)
    assert rig.tracker.plan.stamp == 5.0


def test_no_enable_is_requested_before_a_fresh_vehicle_state():
    # Under load the tracker could see READY before its first vehicle state; an ECU
    # enabled then is driven by a controller that can only emergency-stop.
    rig = Rig(EngageAtZero())
    on_state = rig.tracker.on_state
    rig.tracker.on_state = lambda state: None          # vehicle state withheld
    rig.run(1.0)
    assert rig.ecu.state is EcuState.READY
    assert all(req != int(Request.ENABLE) for _, req in rig.system_requests)
    assert rig.tracker.handshake.phase is Phase.ENGAGING
    assert 'fresh vehicle state' in rig.tracker.handshake.detail
    rig.tracker.on_state = on_state                    # states flow again
    rig.run(1.0)
    assert any(req == int(Request.ENABLE) for _, req in rig.system_requests)
    assert rig.ecu.state is EcuState.ACTIVE
    rig.assert_no_rejections()
