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
from dbw_can_bridge.profile_api import CommandIntent, DbwProfile
from dbw_can_bridge.profiles import load_profile
from eco_common.lead import NO_LEAD, LeadInput, LeadPrediction
from eco_common.spat_trust import DEFAULT_CLEAR_AFTER_S, RedMemory, SpatTrust, Verdict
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
    """Vehicle state straight from the DBW profile's report frames (state_source 'can').

    The profile's interpreter forms it (eco_dbw: ODOMETRY extrapolated by VEHICLE_STATE's
    speed; pacmod3: VEHICLE_SPEED_RPT integrated from the engage point), exactly as the
    bridge does for /vehicle/odom.
    """

    def __init__(self, profile: DbwProfile | None = None, start_s: float = -10.0):
        self.interpreter = (profile or load_profile()).interpreter(start_s)
        self.state: EgoState | None = None

    @property
    def frames(self) -> tuple[str, ...]:
        return self.interpreter.motion_frames

    def on_frame(self, frame: Decoded, now: float) -> EgoState | None:
        sample = self.interpreter.on_frame(frame, now, now)
        if sample is None:
            return None  # not a speed frame, or an invalid speed: the old state goes stale
        self.state = EgoState(s=sample.s, v=sample.v, a=sample.a, stamp=now)
        return self.state


class TrackerCore:
    def __init__(self, controller: LongitudinalController, frames: CommandFrames,
                 handshake: EnableHandshake, signal_group_id: int | None = None,
                 spat_fault_hold: float = DEFAULT_CLEAR_AFTER_S,
                 leads: LeadInput | None = None):
        self.controller = controller
        self.frames = frames
        self.handshake = handshake
        self.signal_group_id = signal_group_id
        self.state: EgoState | None = None
        self.plan: Trajectory | None = None
        self.spat = None  # eco_common.spat_codec.SpatDocument: the last one the trust accepted
        # The stop-line guard's own view of the signal: its own trust, and every red an
        # accepted document announced (no later document turns it green before min_end).
        self.spat_trust = SpatTrust(spat_fault_hold)
        self.reds = RedMemory()
        # the vehicle ahead as the gap layer assumes it (a lost one brakes at its limit)
        self.leads = leads or LeadInput()
        self.lead = NO_LEAD
        self.feedback = EcuFeedback()
        self._was_active = False
        self.interpreter = frames.profile.interpreter()  # the ECU status from its reports

    # -- inputs --------------------------------------------------------------------------

    def on_state(self, state: EgoState) -> None:
        self.state = state

    def on_plan(self, plan: Trajectory) -> None:
        if self.plan is None or plan.stamp >= self.plan.stamp:
            self.plan = plan  # a late, older plan never replaces a newer one

    def on_spat(self, doc, now: float | None = None, sequence: int | None = None) -> Verdict:
        """A decoded document (`now` default: its stamp). Returns the trust's verdict."""
        verdict = self.spat_trust.on_document(doc, doc.stamp if now is None else now, sequence)
        if verdict.accepted:
            self.spat = doc
            self.reds.add(doc)
        return verdict

    def on_spat_publishers(self, count: int, now: float) -> None:
        self.spat_trust.on_publishers(count, now)

    def on_lead(self, lead: LeadPrediction | None, now: float) -> str:
        """A decoded lead message (None: free road) at receive time `now`: '' accepted,
        else why it was rejected (then the last accepted lead ages as if nothing came)."""
        return self.leads.on_lead(lead, now, None if self.state is None else self.state.s)

    def on_report(self, frame: Decoded, now: float) -> None:
        """A decoded frame from the bus: the profile's reports, or a command of another
        sender on one of our IDs (the bridge's /dbw/enable shares eco_dbw's SYSTEM_CMD)."""
        if frame.name in self.interpreter.status_frames:
            self.interpreter.on_frame(frame, now, now)
            status = self.interpreter.status()
            self.handshake.on_system_report(status.state, status.reason, now)
            self.feedback.rx_bad_crc = status.counts.get('rx_bad_crc', 0)
            self.feedback.rx_bad_counter = status.counts.get('rx_bad_counter', 0)
            self.feedback.timeouts = status.counts.get('timeouts', 0)
        elif frame.name == 'SYSTEM_CMD':
            self.frames.observe_foreign(frame)
        else:
            self.interpreter.on_frame(frame, now, now)  # per-system reports (override bits)

    # -- control step --------------------------------------------------------------------

    def red_phase(self, now: float) -> RedPhase | None:
        """The red in force: the latest accepted document's, or a remembered one."""
        if self.spat is None:
            return None
        try:
            group = self.spat.group(self.signal_group_id or None)
        except KeyError:
            return None
        event = group.event_at(now)
        until = event.end() if event is not None and event.state == 'red' else None
        remembered = self.reds.red_until(self.spat.intersection_id, group.id, now)
        if remembered is not None:
            until = remembered if until is None else max(until, remembered)
        return None if until is None else RedPhase(until=until)

    def tick(self, now: float) -> TickResult:
        hs = self.handshake
        hs.check_timeout(now)
        if hs.phase is Phase.ACTIVE:
            if not self._was_active:
                self.controller.reset()  # pedals ramp from zero: the ECU enabled at zero
                self._was_active = True
            self.lead = self.leads.assumed(now)
            out = self.controller.step(now, self.state, self.plan, self.red_phase(now),
                                       self.lead.lead)
            detail = ''
        else:
            out = self._idle_output(now, _PHASE_MODE[hs.phase])
            detail = hs.detail
        fresh = self._state_fresh(now)
        system = hs.system_command(now, may_enable=fresh)
        frames = self.frames.frames(CommandIntent(
            out.throttle_pct, out.brake_decel, hs.pedals_enabled,
            engaging=hs.phase is Phase.ENGAGING and fresh,
            request=system.request if system is not None else None,
            clear=system.clear if system is not None else False))
        return TickResult(frames, out, detail)

    def _state_fresh(self, now: float) -> bool:
        st = self.state
        return st is not None and now - st.stamp <= self.controller.config.safety.state_timeout_s

    def shutdown_frames(self) -> list[can.Message]:
        """Neutral pedals with ENABLE=0, then the profile's disable (eco_dbw SYSTEM_CMD)."""
        self.handshake.shutdown()
        system = self.handshake.system_command(math.inf)
        return self.frames.frames(CommandIntent(0.0, 0.0, False, request=system.request))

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

