"""The ECU enable handshake as a pure state machine: reports in, what to send out.

The ECU's rules (dbw_can_bridge.ecu):
- MANUAL -> READY on valid THROTTLE_CMD/BRAKE_CMD frames with ENABLE=0 (or a CLEAR);
- READY -> ACTIVE on SYSTEM_CMD ENABLE with zero pedal and fresh pedal frames;
- a latched FAULT needs a CLEAR and then a separate ENABLE.

So the tracker streams neutral pedal frames with ENABLE=0 from the start, requests the
enable once READY is reported, and sets ENABLE=1 on the pedal frames only once ACTIVE is
reported. A disengage after having been ACTIVE (timeout, override, disable, fault) is not
re-engaged automatically: the ECU is already safe-stopping the car and the run is
compromised; the tracker reports FAULT and sends neutral frames and a disable.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from dbw_can_bridge.protocol import EcuState, Reason, Request


class Phase(enum.StrEnum):
    WAIT_ECU = 'WAIT_ECU'        # no (recent) SYSTEM_RPT, or MANUAL: streaming neutral frames
    ENGAGING = 'ENGAGING'        # READY (or FAULT being cleared): requesting the enable
    ACTIVE = 'ACTIVE'            # the ECU applies our pedal commands
    DISENGAGED = 'DISENGAGED'    # was ACTIVE, the ECU left ACTIVE: no automatic re-engage
    SHUTDOWN = 'SHUTDOWN'        # we are going away: neutral + disable


@dataclass(frozen=True)
class SystemCommand:
    request: Request
    clear: bool = False


class EnableHandshake:
    def __init__(self, auto_enable: bool = True, system_period_s: float = 0.1,
                 enable_retry_s: float = 0.5, report_timeout_s: float = 0.5,
                 heartbeat: bool = False):
        self.auto_enable = auto_enable
        # SYSTEM_CMD is shared with the bridge's /dbw/enable service: every frame we send
        # is a chance for the two counters to collide, so REQUEST=NONE heartbeats go out
        # only when the ECU is configured to require them.
        self.heartbeat = heartbeat
        self.system_period_s = system_period_s
        self.enable_retry_s = enable_retry_s
        self.report_timeout_s = report_timeout_s
        self.phase = Phase.WAIT_ECU
        self.ecu_state: EcuState | None = None
        self.ecu_reason = Reason.NONE
        self.detail = ''
        self._last_report_t = -math.inf
        self._last_system_t = -math.inf
        self._last_attempt_t = -math.inf

    @property
    def pedals_enabled(self) -> bool:
        """The ENABLE bit of THROTTLE_CMD / BRAKE_CMD."""
        return self.phase is Phase.ACTIVE

    def on_system_report(self, state: EcuState, reason: Reason, now: float) -> None:
        self._last_report_t = now
        self.ecu_state, self.ecu_reason = state, reason
        if self.phase in (Phase.SHUTDOWN, Phase.DISENGAGED):
            return
        if self.phase is Phase.ACTIVE:
            if state is not EcuState.ACTIVE:
                self._disengaged(f'ECU left ACTIVE: {state.name}, reason {reason.name}')
            return
        if state is EcuState.ACTIVE:
            self.phase = Phase.ACTIVE
            self.detail = ''
        elif state in (EcuState.READY, EcuState.FAULT):
            self.phase = Phase.ENGAGING
            self.detail = f'ECU {state.name}'
        else:
            self.phase = Phase.WAIT_ECU
            self.detail = f'ECU {state.name}, reason {reason.name}'

    def check_timeout(self, now: float) -> None:
        """Called every control step: a silent ECU is a lost ECU."""
        if now - self._last_report_t <= self.report_timeout_s:
            return
        if self.phase is Phase.ACTIVE:
            self._disengaged('SYSTEM_RPT lost')
        elif self.phase is Phase.ENGAGING:
            self.phase = Phase.WAIT_ECU
            self.detail = 'SYSTEM_RPT lost'

    def system_command(self, now: float, may_enable: bool = True) -> SystemCommand | None:
        """The SYSTEM_CMD due now, or None (at most one per system_period_s).

        may_enable is False while the tracker has no fresh vehicle state: an ECU enabled
        then would be driven by a controller that can only brake to an emergency stop.
        """
        if self.phase is Phase.SHUTDOWN:
            return SystemCommand(Request.DISABLE)
        if now - self._last_system_t < self.system_period_s - 1e-6:
            return None
        command = self._due_request(now, may_enable)
        if command.request is Request.NONE and not command.clear and not self.heartbeat:
            return None
        self._last_system_t = now
        return command

    def _due_request(self, now: float, may_enable: bool) -> SystemCommand:
        if self.phase is Phase.DISENGAGED:
            # Repeated, not once: a lost frame must not leave the request unsent, and the
            # ECU ignores a disable when it is not ACTIVE.
            return SystemCommand(Request.DISABLE)
        if self.phase is Phase.ENGAGING and not may_enable:
            self.detail = 'waiting for a fresh vehicle state before enabling'
            return SystemCommand(Request.NONE)
        if self.phase is Phase.ENGAGING and self.auto_enable \
                and now - self._last_attempt_t >= self.enable_retry_s - 1e-6:
            self._last_attempt_t = now
            if self.ecu_state is EcuState.FAULT:
                return SystemCommand(Request.NONE, clear=True)  # clear first, enable later
            return SystemCommand(Request.ENABLE)
        return SystemCommand(Request.NONE)

    def shutdown(self) -> None:
        self.phase = Phase.SHUTDOWN

    def _disengaged(self, why: str) -> None:
        self.phase = Phase.DISENGAGED
        self.detail = why
