"""pacmod3: the longitudinal subset of AutonomouStuff's PACMod 3 user CAN interface.

Facts (from astuff/pacmod_dbc as_pacmod.dbc and user_can_protocol.md, astuff/pacmod3_common
pacmod3_can_ids.h and autogen pacmod5.h/.c, astuff/pacmod3 pacmod3_nodelet.cpp; our DBC is
dbc/pacmod3_longitudinal.dbc):

- Motorola signals, DLC 8, no counter or checksum on these frames, undefined bits 0.
- Every system message at 30 Hz; a command missing for 100 ms or more while by-wire
  control is active reverts the system to manual; frames at least 500 µs apart.
- ACCEL_CMD 0x100 / BRAKE_CMD 0x104: ENABLE (1 enables that system, 0 disables it at
  once), IGNORE_OVERRIDES, CLEAR_OVERRIDE, a pedal fraction 0..1 (0.001 per bit).
- GLOBAL_CMD 0x80: CLEAR_FAULTS. GLOBAL_RPT 0x10: system enabled, override active,
  user CAN timeout, system fault, user CAN read errors.
- ACCEL_RPT 0x200 / BRAKE_RPT 0x204: enabled, override, faults, command timeout,
  MANUAL_INPUT (the driver's pedal), COMMANDED_VALUE (echo), OUTPUT_VALUE.
- VEHICLE_SPEED_RPT 0x400 (0.01 m/s, valid bit), LINEAR_ACCEL_RPT 0x419 (0.01 m/s²).
- STEERING_CMD 0x12C / STEERING_RPT 0x22C are decoded as steering and ignored.

Bench choices (not PACMod facts, documented in docs/packages/dbw_can_bridge.md):
- the brake pedal fraction maps linearly to a deceleration, 1.0 = BRAKE_FULL_DECEL;
- PACMod reports no position: it is the speed integrated from the first report showing
  by-wire control enabled, starting at `start_s` (the ECU sim holds the car there until
  then), so the engage point is the origin of the approach coordinate;
- the emulator enables the accelerator and the brake together (both ENABLE=1, zero
  accelerator command), counts unreadable frames in USR_CAN_READ_ERRORS without acting
  on them (as PACMod does), ignores IGNORE_OVERRIDES, and after a disengage uses the
  bench's safe stop as the stand-in for the safety driver.
"""
from __future__ import annotations

import can
from eco_common.trajectory import OdomSample

from dbw_can_bridge.codec import INTEGRITY_NONE, DbwCodec, Decoded, Rejected
from dbw_can_bridge.profile_api import (
    ActuatorReport,
    Commander,
    CommandIntent,
    DbwProfile,
    EcuPort,
    EcuStatus,
    ReportInterpreter,
    clamp,
)
from dbw_can_bridge.protocol import DriveMode, EcuState, Reason, Request

GLOBAL_RPT, GLOBAL_CMD = 0x10, 0x80
ACCEL_CMD, BRAKE_CMD, STEERING_CMD = 0x100, 0x104, 0x12C
PERIOD_S = 1.0 / 30.0
COMMAND_TIMEOUT_S = 0.100
FRAME_SEPARATION_S = 0.0005
BRAKE_FULL_DECEL = 8.0  # m/s² at BRAKE_CMD = 1.0 (bench choice)
READ_ERRORS_SATURATION = 65535
_SYSTEM_RPTS = ('ACCEL_RPT', 'BRAKE_RPT')


def throttle_fraction(pct: float) -> float:
    return round(clamp(pct / 100.0, 0.0, 1.0), 3)


def brake_fraction(decel: float) -> float:
    return round(clamp(decel / BRAKE_FULL_DECEL, 0.0, 1.0), 3)


class Pacmod3Commander(Commander):
    """ACCEL_CMD and BRAKE_CMD every step, GLOBAL_CMD CLEAR_FAULTS on a clear.

    PACMod has no separate enable request: ENABLE=1 on the command frames is the request.
    It is set once the handshake asks for the enable and stays while it is engaging or
    ACTIVE; any other phase sends ENABLE=0 (which disables at once).
    """

    def __init__(self, codec: DbwCodec):
        super().__init__(codec)
        self._engage = False

    def frames(self, intent: CommandIntent) -> list[can.Message]:
        if intent.request is Request.ENABLE:
            self._engage = True
        if not (intent.enable or intent.engaging) or intent.request is Request.DISABLE:
            self._engage = False
        enable = int(intent.enable or (intent.engaging and self._engage))
        out = [self.codec.encode('ACCEL_CMD', {'ENABLE': enable,
                                               'ACCEL_CMD': throttle_fraction(intent.throttle_pct)}),
               self.codec.encode('BRAKE_CMD', {'ENABLE': enable,
                                               'BRAKE_CMD': brake_fraction(intent.brake_decel)})]
        if intent.clear:
            out.append(self.codec.encode('GLOBAL_CMD', {'CLEAR_FAULTS': 1}))
        return out


class Pacmod3Interpreter(ReportInterpreter):
    status_frames = ('GLOBAL_RPT',)
    motion_frames = ('VEHICLE_SPEED_RPT',)

    def __init__(self, start_s: float = -10.0):
        super().__init__(start_s)
        self._global: dict = {}
        self._rpt: dict[str, dict] = {}
        self._engaged = False  # position integrates from the first enabled report
        self._s = start_s
        self._last: tuple[float, float] | None = None  # (received, speed)
        self._accel = 0.0
        self._was_enabled = False
        self._timeouts = 0

    def on_frame(self, frame: Decoded, now: float, received: float) -> OdomSample | None:
        sig = frame.signals
        name = frame.name
        if name == 'GLOBAL_RPT':
            enabled = bool(sig['PACMOD_SYSTEM_ENABLED'])
            if self._was_enabled and not enabled and sig['USR_CAN_TIMEOUT']:
                self._timeouts += 1
            self._was_enabled = enabled
            self._global = sig
        elif name in _SYSTEM_RPTS:
            self._rpt[name] = sig
        elif name == 'LINEAR_ACCEL_RPT':
            if sig['LONGITUDNAL_VALID']:
                self._accel = float(sig['LONGITUDNAL_ACCEL'])
        elif name == 'VEHICLE_SPEED_RPT':
            if not sig['VEHICLE_SPEED_VALID']:
                self._last = None
                return None
            v = float(sig['VEHICLE_SPEED'])
            if self._engaged and self._last is not None:
                dt = received - self._last[0]
                if 0.0 < dt <= 1.0:
                    self._s += 0.5 * (v + self._last[1]) * dt
            self._last = (received, v)
            return OdomSample(received, self._s, v, self._accel)
        if name != 'VEHICLE_SPEED_RPT' and (sig.get('PACMOD_SYSTEM_ENABLED')
                                            or sig.get('ENABLED')) and name != 'STEERING_RPT':
            self._engaged = True
        return None

    def speed_invalid(self, frame: Decoded) -> bool:
        return frame.name == 'VEHICLE_SPEED_RPT' and not frame.signals['VEHICLE_SPEED_VALID']

    def status(self) -> EcuStatus | None:
        g = self._global
        if not g:
            return None
        override = bool(g['PACMOD_SYSTEM_OVERRIDE_ACTIVE']) or any(
            r.get('OVERRIDE_ACTIVE') for r in self._rpt.values())
        fault = bool(g['PACMOD_SYSTEM_FAULT_ACTIVE'] or g['CONFIG_FAULT_ACTIVE'])
        timeout = bool(g['USR_CAN_TIMEOUT'])
        if g['PACMOD_SYSTEM_ENABLED']:
            state, reason = EcuState.ACTIVE, Reason.NONE
        elif fault:
            state, reason = EcuState.FAULT, Reason.NONE
        elif override:
            state, reason = EcuState.MANUAL, Reason.OVERRIDE
        elif timeout:
            state, reason = EcuState.MANUAL, Reason.TIMEOUT
        else:
            state, reason = EcuState.READY, Reason.NONE
        return EcuStatus(state, reason, override=override,
                         counts={'rx_invalid': int(g['USR_CAN_READ_ERRORS']),
                                 'timeouts': self._timeouts})

    def actuators(self) -> ActuatorReport:
        acc, brk = self._rpt.get('ACCEL_RPT', {}), self._rpt.get('BRAKE_RPT', {})
        return ActuatorReport(100.0 * acc.get('COMMANDED_VALUE', 0.0),
                              100.0 * acc.get('OUTPUT_VALUE', 0.0),
                              BRAKE_FULL_DECEL * brk.get('COMMANDED_VALUE', 0.0),
                              BRAKE_FULL_DECEL * brk.get('OUTPUT_VALUE', 0.0))


class Pacmod3Port(EcuPort):
    input_ids = (GLOBAL_CMD, ACCEL_CMD, BRAKE_CMD, STEERING_CMD)
    # the enable state goes out before the speed of the same tick (see the interpreter)
    report_periods_s = {name: PERIOD_S for name in
                        ('GLOBAL_RPT', 'ACCEL_RPT', 'BRAKE_RPT', 'STEERING_RPT',
                         'VEHICLE_SPEED_RPT', 'LINEAR_ACCEL_RPT')}

    def __init__(self, codec: DbwCodec):
        super().__init__(codec)
        self._enable = {ACCEL_CMD: False, BRAKE_CMD: False}

    def on_frame(self, ecu, msg: can.Message, now: float) -> Decoded | Rejected:
        result = ecu.decode_input(msg, now)
        if isinstance(result, Rejected):
            ecu.counts.rx_invalid += 1  # USR_CAN_READ_ERRORS; PACMod does not act on it
            return result
        sig = result.signals
        fid = result.frame_id
        if fid == STEERING_CMD:
            ecu.counts.rx_ignored += 1  # steering is not emulated
            return result
        ecu.valid_frame(fid)
        if fid == GLOBAL_CMD:
            if sig['CLEAR_FAULTS'] and ecu.state is EcuState.FAULT:
                ecu.clear(now)
            return result
        enable = bool(sig['ENABLE'])
        if fid == ACCEL_CMD:
            ecu.command('throttle', now, 100.0 * sig['ACCEL_CMD'], enable)
        else:
            ecu.command('brake', now, BRAKE_FULL_DECEL * sig['BRAKE_CMD'], enable)
        self._enable[fid] = enable
        if sig['CLEAR_OVERRIDE'] and ecu.override_latched:
            ecu.clear(now)
        if not enable:
            ecu.request_disable(Reason.DISABLE_CMD)  # ENABLE=0 disables at once
            ecu.mark_ready()
        elif ecu.state is not EcuState.ACTIVE:
            ecu.mark_ready()
            if all(self._enable.values()) and ecu.state is EcuState.READY:
                ecu.request_enable(now)
        return result

    def report_signals(self, ecu, name: str) -> dict:
        active = ecu.state is EcuState.ACTIVE
        fault = ecu.state is EcuState.FAULT
        veh = ecu.vehicle
        if name == 'GLOBAL_RPT':
            timeout = ecu.command_timed_out('throttle') or ecu.command_timed_out('brake')
            return {'PACMOD_SYSTEM_ENABLED': active,
                    'PACMOD_SYSTEM_OVERRIDE_ACTIVE': ecu.override_latched,
                    'USR_CAN_TIMEOUT': timeout, 'PACMOD_SYSTEM_FAULT_ACTIVE': fault,
                    'USR_CAN_READ_ERRORS': min(ecu.counts.rx_invalid, READ_ERRORS_SATURATION)}
        if name in _SYSTEM_RPTS:
            throttle = name == 'ACCEL_RPT'
            driver = ecu.drive_mode is DriveMode.DRIVER and not ecu.held
            if throttle:
                manual = ecu.throttle_request / 100.0 if driver else 0.0
                commanded = ecu.applied_command('throttle') / 100.0
                output = veh.throttle_output_pct / 100.0
            else:
                manual = ecu.brake_request / BRAKE_FULL_DECEL if driver else 0.0
                commanded = ecu.applied_command('brake') / BRAKE_FULL_DECEL
                output = veh.brake_output_decel / BRAKE_FULL_DECEL
            return {'ENABLED': active, 'OVERRIDE_ACTIVE': ecu.override_latched,
                    'PACMOD_FAULT': fault,
                    'COMMAND_TIMEOUT': ecu.command_timed_out('throttle' if throttle else 'brake'),
                    'MANUAL_INPUT': clamp(manual, 0.0, 1.0),
                    'COMMANDED_VALUE': clamp(commanded, 0.0, 1.0),
                    'OUTPUT_VALUE': clamp(output, 0.0, 1.0)}
        if name == 'STEERING_RPT':
            return {}
        speed, accel = ecu.measured_speed_accel()
        if name == 'VEHICLE_SPEED_RPT':
            return {'VEHICLE_SPEED': ecu.clip(name, 'VEHICLE_SPEED', speed),
                    'VEHICLE_SPEED_VALID': 1}
        return {'LONGITUDNAL_NEW_DATA_RX': 1, 'LONGITUDNAL_VALID': 1,
                'LONGITUDNAL_ACCEL': ecu.clip(name, 'LONGITUDNAL_ACCEL', accel)}


class Pacmod3Profile(DbwProfile):
    name = 'pacmod3'
    description = 'AutonomouStuff PACMod 3, longitudinal subset (GLOBAL, ACCEL, BRAKE, speed)'
    dbc_file = 'pacmod3_longitudinal.dbc'
    integrity = INTEGRITY_NONE
    command_period_s = PERIOD_S
    command_timeout_s = COMMAND_TIMEOUT_S
    motion_period_s = PERIOD_S
    status_period_s = PERIOD_S
    frame_separation_s = FRAME_SEPARATION_S
    report_frames = tuple(Pacmod3Port.report_periods_s)

    commander_class = Pacmod3Commander
    interpreter_class = Pacmod3Interpreter
    port_class = Pacmod3Port
