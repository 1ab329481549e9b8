"""eco_dbw: the bench's own DBW interface (dbc/eco_dbw.dbc, 0x1A0-0x1C0).

Counters and CRC-8 on every frame, a 16-bit freshness value and an optional MAC on the
commands, pedal position % for the throttle, deceleration m/s² for the brake, a separate
SYSTEM_CMD enable, the position in ODOMETRY. docs/packages/dbw_can_bridge.md has the rules.
"""
from __future__ import annotations

from collections import deque

import can
from eco_common.trajectory import OdomSample

from dbw_can_bridge import protocol as p
from dbw_can_bridge.codec import DbwCodec, Decoded, Rejected, RejectReason
from dbw_can_bridge.profile_api import (
    ActuatorReport,
    Commander,
    CommandIntent,
    DbwProfile,
    EcuPort,
    EcuStatus,
    ReportInterpreter,
)
from dbw_can_bridge.protocol import EcuState, Reason, Request
from dbw_can_bridge.vehicle_model import STANDSTILL_SPEED

PEDAL_MAX_PCT = 100.0
DECEL_MAX = 8.0
ECHO_MEMORY = 8
COMMAND_FRAMES = ('THROTTLE_CMD', 'BRAKE_CMD', 'SYSTEM_CMD')
_MAX_STAMP_GAP_S = 1.0  # ODOMETRY to VEHICLE_STATE gaps beyond this are not extrapolated


class EcoDbwCommander(Commander):
    """THROTTLE_CMD, BRAKE_CMD (every step) and SYSTEM_CMD (on demand), each with its own
    rolling freshness counter, consumed only by a frame that was sent."""

    def __init__(self, codec: DbwCodec):
        super().__init__(codec)
        self.counters = {name: codec.new_counter(name) for name in COMMAND_FRAMES}
        # Transports such as UDP multicast loop our frames back, late under load: a frame is
        # ours when its bytes (counter and CRC included) equal one of the last 8 we sent on
        # that ID; fewer than the 16 counter values, so a later sender is never mistaken.
        self._recent = {codec.frame_id(name): deque(maxlen=ECHO_MEMORY)
                        for name in COMMAND_FRAMES}

    def pedals(self, throttle_pct: float, brake_decel: float, enable: bool,
               clear: bool = False) -> tuple[can.Message, can.Message]:
        # The shaper never exceeds these, but a frame must never fail to encode mid-drive.
        throttle_pct = min(max(throttle_pct, 0.0), PEDAL_MAX_PCT)
        brake_decel = min(max(brake_decel, 0.0), DECEL_MAX)
        throttle = self.codec.encode(
            'THROTTLE_CMD', {'PEDAL_CMD': throttle_pct, 'ENABLE': int(enable),
                             'CLEAR': int(clear)}, self.counters['THROTTLE_CMD'].value)
        brake = self.codec.encode(
            'BRAKE_CMD', {'DECEL_CMD': brake_decel, 'ENABLE': int(enable),
                          'CLEAR': int(clear)}, self.counters['BRAKE_CMD'].value)
        return throttle, brake

    def system(self, request: Request, clear: bool = False) -> can.Message:
        return self.codec.encode('SYSTEM_CMD', {'REQUEST': int(request), 'CLEAR': int(clear)},
                                 self.counters['SYSTEM_CMD'].value)

    def frames(self, intent: CommandIntent) -> list[can.Message]:
        out = list(self.pedals(intent.throttle_pct, intent.brake_decel, intent.enable))
        if intent.request is not None or intent.clear:
            out.append(self.system(intent.request or Request.NONE, intent.clear))
        return out

    def commit(self, msg: can.Message) -> None:
        name = self.codec.frame_name(msg.arbitration_id)
        self.counters[name].next()
        self._recent[msg.arbitration_id].append(bytes(msg.data))

    def is_own_echo(self, msg: can.Message) -> bool:
        recent = self._recent.get(msg.arbitration_id)
        return recent is not None and bytes(msg.data) in recent

    def observe_foreign(self, frame: Decoded) -> None:
        if frame.name in self.counters:
            self.counters[frame.name].continue_after(frame.counter)


class EcoDbwInterpreter(ReportInterpreter):
    """SYSTEM_RPT -> status; ODOMETRY (20 ms) + VEHICLE_STATE (10 ms) -> odometry: each
    VEHICLE_STATE yields a sample whose position is the last ODOMETRY distance
    extrapolated by the current speed (not while HELD)."""

    status_frames = ('SYSTEM_RPT',)
    motion_frames = ('VEHICLE_STATE', 'ODOMETRY')

    def __init__(self, start_s: float = -10.0):
        super().__init__(start_s)
        self._status: EcuStatus | None = None
        self._odo: tuple[float, bool, float, float] | None = None  # s, held, now, received
        self._thr: dict = {}
        self._brk: dict = {}

    def on_frame(self, frame: Decoded, now: float, received: float) -> OdomSample | None:
        sig = frame.signals
        if frame.name == 'SYSTEM_RPT':
            self._status = EcuStatus(
                state=EcuState(int(sig['STATE'])), reason=_reason(int(sig['REASON'])),
                override=bool(sig['OVERRIDE']), safe_stop=bool(sig['SAFE_STOP']),
                conflict=bool(sig['CONFLICT']),
                counts={'rx_bad_crc': int(sig['RX_BAD_CRC']),
                        'rx_bad_counter': int(sig['RX_BAD_COUNTER']),
                        'rx_invalid': int(sig['RX_INVALID']), 'timeouts': int(sig['TIMEOUTS']),
                        'rejects_in_a_row': int(sig['REJECTS_IN_A_ROW']),
                        'conflicts': int(self._brk.get('CONFLICTS', 0))})
        elif frame.name == 'THROTTLE_RPT':
            self._thr = sig
        elif frame.name == 'BRAKE_RPT':
            self._brk = sig
        elif frame.name == 'ODOMETRY':
            self._odo = (float(sig['DISTANCE']), bool(sig['HELD']), now, received)
        elif frame.name == 'VEHICLE_STATE':
            speed = float(sig['SPEED'])
            if speed <= p.SPEED_INVALID + 1e-6 or self._odo is None:
                return None
            s, held, odo_now, odo_received = self._odo
            gap = received - odo_received
            if not 0.0 <= gap <= _MAX_STAMP_GAP_S:
                gap = now - odo_now
            return OdomSample(received, s + (0.0 if held else speed * gap), speed,
                              float(sig['ACCEL']))
        return None

    def speed_invalid(self, frame: Decoded) -> bool:
        return frame.name == 'VEHICLE_STATE' and frame.signals['SPEED'] <= p.SPEED_INVALID + 1e-6

    def status(self) -> EcuStatus | None:
        return self._status

    def actuators(self) -> ActuatorReport:
        return ActuatorReport(float(self._thr.get('PEDAL_CMD', 0.0)),
                              float(self._thr.get('PEDAL_OUTPUT', 0.0)),
                              float(self._brk.get('DECEL_CMD', 0.0)),
                              float(self._brk.get('DECEL_OUTPUT', 0.0)))


def _reason(raw: int) -> Reason:
    try:
        return Reason(raw)
    except ValueError:
        return Reason.NONE


class EcoDbwPort(EcuPort):
    input_ids = p.ECU_INPUT_IDS
    # Within a tick, ODOMETRY goes out just before VEHICLE_STATE so a receiver that
    # extrapolates position by speed starts from the distance of the same tick.
    report_periods_s = {name: p.REPORT_PERIODS_S[name] for name in
                        ('ODOMETRY', 'VEHICLE_STATE', 'THROTTLE_RPT', 'BRAKE_RPT', 'SYSTEM_RPT')}

    def counter_resync_s(self, ecu) -> dict[int, float]:
        cfg = ecu.config
        return {p.THROTTLE_CMD: cfg.command_timeout_s, p.BRAKE_CMD: cfg.command_timeout_s,
                p.SYSTEM_CMD: cfg.system_cmd_timeout_s, p.DRIVER_OVERRIDE_TEST: 1.0}

    def on_frame(self, ecu, msg: can.Message, now: float) -> Decoded | Rejected:
        result = ecu.decode_input(msg, now)
        if isinstance(result, Rejected):
            self._rejected(ecu, result, now)
        else:
            self._valid(ecu, result, now)
        return result

    def _rejected(self, ecu, rejected: Rejected, now: float) -> None:
        flags = ecu.flags(rejected.frame_id)
        counts = ecu.counts
        fault_now = False
        if rejected.reason is RejectReason.BAD_CRC:
            counts.rx_bad_crc += 1
            flags.bad_crc = True
            reason = Reason.BAD_CRC
        elif rejected.reason in (RejectReason.BAD_COUNTER, RejectReason.COUNTER_CONFLICT):
            counts.rx_bad_counter += 1
            flags.bad_counter = True
            reason = Reason.BAD_COUNTER
            if rejected.reason is RejectReason.COUNTER_CONFLICT:
                reason, fault_now = Reason.COUNTER_CONFLICT, True
        elif rejected.reason is RejectReason.BAD_MAC:
            counts.rx_bad_mac += 1
            if ecu.config.auth_failure == 'reject':
                ecu._event(Reason.BAD_MAC)  # dropped and reported; the stream goes on
                return
            reason, fault_now = Reason.BAD_MAC, True
        else:
            counts.rx_invalid += 1
            reason = Reason.INVALID_FRAME
        ecu.reject(reason, now, fault_now=fault_now)

    def _valid(self, ecu, frame: Decoded, now: float) -> None:
        ecu.valid_frame(frame.frame_id)
        sig = frame.signals
        if frame.frame_id in (p.THROTTLE_CMD, p.BRAKE_CMD):
            throttle = frame.frame_id == p.THROTTLE_CMD
            value = sig['PEDAL_CMD'] if throttle else sig['DECEL_CMD']
            ecu.command('throttle' if throttle else 'brake', now, value, bool(sig['ENABLE']))
            if sig['CLEAR']:
                ecu.clear(now)
            elif not sig['ENABLE']:
                ecu.mark_ready()
        elif frame.frame_id == p.SYSTEM_CMD:
            ecu.system_seen(now)
            if sig['CLEAR']:
                ecu.clear(now)  # an enable in the same frame is ignored: it must be separate
            elif sig['REQUEST'] == Request.ENABLE:
                ecu.request_enable(now)
            elif sig['REQUEST'] == Request.DISABLE:
                ecu.request_disable()
        elif frame.frame_id == p.DRIVER_OVERRIDE_TEST:
            ecu.set_override(bool(sig['OVERRIDE']))

    def report_signals(self, ecu, name: str) -> dict:
        now_fault = ecu.state is EcuState.FAULT
        common = {'ENABLED': ecu.state is EcuState.ACTIVE, 'OVERRIDE': ecu.override_latched,
                  'FAULT': now_fault}
        veh = ecu.vehicle
        if name == 'THROTTLE_RPT':
            flags = ecu.flags(p.THROTTLE_CMD)
            # the command in force, not the last one asked (ecu.applied_command)
            applied = ecu.clip(name, 'PEDAL_CMD', ecu.applied_command('throttle'))
            return {**common, 'PEDAL_CMD': applied,
                    'PEDAL_OUTPUT': ecu.clip(name, 'PEDAL_OUTPUT', veh.throttle_output_pct),
                    'TIMEOUT': ecu.command_timed_out('throttle'), 'BAD_CRC': flags.bad_crc,
                    'BAD_COUNTER': flags.bad_counter}
        if name == 'BRAKE_RPT':
            flags = ecu.flags(p.BRAKE_CMD)
            applied = ecu.clip(name, 'DECEL_CMD', ecu.applied_command('brake'))
            return {**common, 'DECEL_CMD': applied,
                    'DECEL_OUTPUT': ecu.clip(name, 'DECEL_OUTPUT', veh.brake_output_decel),
                    'TIMEOUT': ecu.command_timed_out('brake'), 'BAD_CRC': flags.bad_crc,
                    'BAD_COUNTER': flags.bad_counter, 'CONFLICT': ecu.conflict,
                    'CONFLICTS': min(ecu.counts.conflicts, p.COUNT_SATURATION)}
        if name == 'VEHICLE_STATE':
            speed, accel = ecu.measured_speed_accel()
            return {'SPEED': ecu.clip(name, 'SPEED', speed),
                    'ACCEL': ecu.clip(name, 'ACCEL', accel),
                    'STANDSTILL': abs(veh.state.v) <= STANDSTILL_SPEED}
        if name == 'ODOMETRY':
            return {'DISTANCE': ecu.clip(name, 'DISTANCE', veh.state.s), 'HELD': ecu.held}
        sat = p.COUNT_SATURATION
        c = ecu.counts
        return {'STATE': int(ecu.state), 'OVERRIDE': ecu.override_latched,
                'SAFE_STOP': ecu.safe_stop, 'CONFLICT': ecu.conflict,
                'REASON': int(ecu.reason), 'RX_BAD_CRC': min(c.rx_bad_crc, sat),
                'RX_BAD_COUNTER': min(c.rx_bad_counter, sat), 'TIMEOUTS': min(c.timeouts, sat),
                'RX_INVALID': min(c.rx_invalid + c.rx_bad_mac, sat),
                'REJECTS_IN_A_ROW': min(c.rejects_in_a_row, p.REJECTS_IN_A_ROW_SATURATION)}


class EcoDbwProfile(DbwProfile):
    name = 'eco_dbw'
    description = 'the bench\'s own DBW set (0x1A0-0x1C0): counters, CRC-8, freshness, MAC'
    dbc_file = 'eco_dbw.dbc'
    command_period_s = 0.020  # THROTTLE_CMD / BRAKE_CMD cycle (GenMsgCycleTime)
    command_timeout_s = p.COMMAND_TIMEOUT_S
    motion_period_s = p.REPORT_PERIODS_S['VEHICLE_STATE']
    status_period_s = p.REPORT_PERIODS_S['SYSTEM_RPT']
    supports_auth = True
    report_frames = tuple(EcoDbwPort.report_periods_s)

    commander_class = EcoDbwCommander
    interpreter_class = EcoDbwInterpreter
    port_class = EcoDbwPort
