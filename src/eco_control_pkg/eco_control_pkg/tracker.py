"""The tracker without ROS: handshake + controller + command frames, driven by a clock.

The node feeds it (plans, vehicle states, SPaT, decoded CAN reports) and calls `tick(now)`
at the control rate; `tick` returns the frames to send and the status to publish. The same
object runs against dbw_can_bridge's EcuCore in simulated time in the tests.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import can
from dbw_can_bridge.codec import Decoded
from dbw_can_bridge.protocol import SPEED_INVALID, EcuState, Reason
from eco_common.trajectory import EgoState, Trajectory

from eco_control_pkg.controller import ControlOutput, LongitudinalController, Mode
from eco_control_pkg.frames import CommandFrames
from eco_control_pkg.handshake import EnableHandshake, Phase
from eco_control_pkg.safety import RedPhase

_PHASE_MODE = {Phase.WAIT_ECU: Mode.WAIT_ECU, Phase.ENGAGING: Mode.ENGAGING,
               Phase.DISENGAGED: Mode.FAULT, Phase.SHUTDOWN: Mode.FAULT}


@dataclass
class EcuFeedback:
    """The ECU's own reception counters from SYSTEM_RPT (for the status)."""
    rx_bad_crc: int = 0
    rx_bad_counter: int = 0
    timeouts: int = 0


@dataclass(frozen=True)
class TickResult:
    frames: list[can.Message]
    output: ControlOutput
    detail: str  # why the tracker is not driving (handshake), or ''


class CanStateEstimate:
    """Vehicle state straight from VEHICLE_STATE (10 ms) and ODOMETRY (20 ms) frames.

    The position between two ODOMETRY frames is extrapolated with the latest speed, so a
    state can be formed at the rate of the faster frame.
    """

    def __init__(self):
        self._distance: tuple[float, float] | None = None  # (s, received at)
        self.state: EgoState | None = None

    def on_frame(self, frame: Decoded, now: float) -> EgoState | None:
        sig = frame.signals
        if frame.name == 'ODOMETRY':
            self._distance = (float(sig['DISTANCE']), now)
            return None
        if frame.name != 'VEHICLE_STATE' or self._distance is None:
            return None
        speed = float(sig['SPEED'])
        if speed <= SPEED_INVALID + 1e-6:
            return None  # the sensor says invalid: keep the old state, which then goes stale
        s0, t0 = self._distance
        self.state = EgoState(s=s0 + max(speed, 0.0) * (now - t0), v=speed,
                              a=float(sig['ACCEL']), stamp=now)
        return self.state


class TrackerCore:
    def __init__(self, controller: LongitudinalController, frames: CommandFrames,
                 handshake: EnableHandshake, signal_group_id: int | None = None):
        self.controller = controller
        self.frames = frames
        self.handshake = handshake
        self.signal_group_id = signal_group_id
        self.state: EgoState | None = None
        self.plan: Trajectory | None = None
        self.spat = None  # eco_common.spat_codec.SpatDocument
        self.feedback = EcuFeedback()
        self._was_active = False

    # -- inputs --------------------------------------------------------------------------

    def on_state(self, state: EgoState) -> None:
        self.state = state

    def on_plan(self, plan: Trajectory) -> None:
        if self.plan is None or plan.stamp >= self.plan.stamp:
            self.plan = plan  # a late, older plan never replaces a newer one

    def on_spat(self, doc) -> None:
        self.spat = doc

    def on_report(self, frame: Decoded, now: float) -> None:
        sig = frame.signals
        if frame.name == 'SYSTEM_RPT':
            self.handshake.on_system_report(EcuState(int(sig['STATE'])),
                                            _reason(int(sig['REASON'])), now)
            self.feedback.rx_bad_crc = int(sig.get('RX_BAD_CRC', 0))
            self.feedback.rx_bad_counter = int(sig.get('RX_BAD_COUNTER', 0))
            self.feedback.timeouts = int(sig.get('TIMEOUTS', 0))
        elif frame.name == 'SYSTEM_CMD':
            self.frames.observe_foreign(frame.name, frame.counter)

    # -- control step --------------------------------------------------------------------

    def red_phase(self, now: float) -> RedPhase | None:
        if self.spat is None:
            return None
        try:
            group = self.spat.group(self.signal_group_id or None)
        except KeyError:
            return None
        event = group.event_at(now)
        if event is None or event.state != 'red':
            return None
        return RedPhase(until=event.end())

    def tick(self, now: float) -> TickResult:
        hs = self.handshake
        hs.check_timeout(now)
        if hs.phase is Phase.ACTIVE:
            if not self._was_active:
                self.controller.reset()  # pedals ramp from zero: the ECU enabled at zero
                self._was_active = True
            out = self.controller.step(now, self.state, self.plan, self.red_phase(now))
            detail = ''
        else:
            out = self._idle_output(now, _PHASE_MODE[hs.phase])
            detail = hs.detail
        pedal = self.frames.pedals(out.throttle_pct, out.brake_decel, hs.pedals_enabled)
        frames = [pedal.throttle, pedal.brake]
        system = hs.system_command(now, may_enable=self._state_fresh(now))
        if system is not None:
            frames.append(self.frames.system(system.request, system.clear))
        return TickResult(frames, out, detail)

    def _state_fresh(self, now: float) -> bool:
        st = self.state
        return st is not None and now - st.stamp <= self.controller.config.safety.state_timeout_s

    def shutdown_frames(self) -> list[can.Message]:
        """Neutral pedals with ENABLE=0, then SYSTEM_CMD DISABLE."""
        self.handshake.shutdown()
        pedal = self.frames.pedals(0.0, 0.0, enable=False)
        system = self.handshake.system_command(math.inf)
        return [pedal.throttle, pedal.brake, self.frames.system(system.request)]

    def _idle_output(self, now: float, mode: Mode) -> ControlOutput:
        st = self.state
        plan = self.plan
        kw = {}
        if st is not None:
            kw.update(s=st.s, v=st.v, state_age_s=now - st.stamp)
        if plan is not None:
            ref = plan.sample(now)
            kw.update(s_ref=ref.s, v_ref=ref.v, a_ref=ref.a, plan_age_s=now - plan.stamp)
        error = self.handshake.detail if mode is Mode.FAULT else ''
        return ControlOutput(mode=mode, a_cmd=0.0, throttle_pct=0.0, brake_decel=0.0,
                             error=error, **kw)


def _reason(raw: int) -> Reason:
    try:
        return Reason(raw)
    except ValueError:
        return Reason.NONE
