"""The CAN-to-ROS bridge's logic without ROS: report frames in, odometry samples and status out.

Position comes at 20 ms (ODOMETRY), speed at 10 ms (VEHICLE_STATE). Each VEHICLE_STATE
yields an odometry sample whose position is the last ODOMETRY distance extrapolated by
the current speed over the time since it was received, so the published state is never
more than one 10 ms frame old.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import can

from dbw_can_bridge import protocol as p
from dbw_can_bridge.codec import CounterCheck, DbwCodec, Decoded, Rejected, RejectReason
from dbw_can_bridge.protocol import EcuState, Reason

LEVEL_OK, LEVEL_WARN, LEVEL_ERROR = 0, 1, 2


@dataclass(frozen=True)
class OdomSample:
    stamp: float  # receipt time of the VEHICLE_STATE frame (see receipt_time), s
    s: float  # position along the approach incl. the distance offset, m
    v: float
    a: float


@dataclass(frozen=True)
class BridgeStatus:
    level: int
    message: str
    values: dict  # KeyValue pairs, already strings


@dataclass
class BridgeCounts:
    rx_frames: int = 0
    bad_crc: int = 0
    bad_counter: int = 0
    invalid: int = 0
    speed_invalid: int = 0
    report_timeouts: int = 0
    odom_published: int = 0


@dataclass
class _Latest:
    t: float = -math.inf  # receipt, node clock
    signals: dict = field(default_factory=dict)
    rx_stamp: float = 0.0  # receipt_time()


_MAX_STAMP_GAP_S = 1.0  # ODOMETRY to VEHICLE_STATE gaps beyond this are not extrapolated
_SAME_CLOCK_S = 0.5  # a bus timestamp this close to the node clock shares its time base


def receipt_time(msg: can.Message, now: float) -> float:
    """When the frame arrived: the bus's receive timestamp (kernel time on udp_multicast
    and socketcan, free of this thread's scheduling delay) when it is on the node's clock,
    else `now`. Under simulated ROS time the two differ and `now` is used.
    """
    stamp = msg.timestamp or 0.0
    return stamp if stamp > 0.0 and abs(now - stamp) <= _SAME_CLOCK_S else now


class BridgeCore:
    def __init__(self, codec: DbwCodec | None = None, distance_offset_m: float = 0.0,
                 vehicle_state_timeout_s: float = 0.05, system_report_timeout_s: float = 0.5):
        self.codec = codec or DbwCodec()
        self.distance_offset_m = distance_offset_m
        self.vehicle_state_timeout_s = vehicle_state_timeout_s
        self.system_report_timeout_s = system_report_timeout_s
        self.counts = BridgeCounts()
        self.latest: dict[str, _Latest] = {name: _Latest() for name in p.REPORT_PERIODS_S}
        self.last_system_cmd_counter: int | None = None
        self._check = CounterCheck(resync_after_s=0.5)
        self._timed_out = False
        self._rejections_seen = 0

    def on_frame(self, msg: can.Message, now: float) -> OdomSample | None:
        frame_id = msg.arbitration_id
        if frame_id == p.SYSTEM_CMD and not msg.is_extended_id:
            # not ours to check, but the enable service continues this ID's counter
            seen = self.codec.decode(msg)
            if isinstance(seen, Decoded):
                self.last_system_cmd_counter = seen.counter
            return None
        if frame_id not in p.REPORT_IDS or msg.is_extended_id:
            return None
        self.counts.rx_frames += 1
        got = self.codec.decode(msg, self._check, now)
        if isinstance(got, Rejected):
            if got.reason is RejectReason.BAD_CRC:
                self.counts.bad_crc += 1
            elif got.reason is RejectReason.BAD_COUNTER:
                self.counts.bad_counter += 1
                # the values are authentic (CRC passed): a lost report is no reason to
                # drop the next good one, so decode it without the counter check
                got = self.codec.decode(msg)
            else:
                self.counts.invalid += 1
            if isinstance(got, Rejected):
                return None
        received = receipt_time(msg, now)
        self.latest[got.name] = _Latest(now, got.signals, received)
        if got.name != 'VEHICLE_STATE':
            return None
        speed = got.signals['SPEED']
        if speed <= p.SPEED_INVALID + 1e-6:
            self.counts.speed_invalid += 1
            return None
        odo = self.latest['ODOMETRY']
        if odo.t == -math.inf:
            return None  # no position yet
        # a held vehicle (ECU run-up hold) reports v0 at a frozen position
        gap = received - odo.rx_stamp
        if not 0.0 <= gap <= _MAX_STAMP_GAP_S:
            gap = now - odo.t
        moved = 0.0 if odo.signals.get('HELD') else speed * gap
        s = odo.signals['DISTANCE'] + moved + self.distance_offset_m
        self.counts.odom_published += 1
        return OdomSample(received, s, speed, got.signals['ACCEL'])

    # --------------------------------------------------------------- queries
    def ecu_state(self) -> EcuState | None:
        rpt = self.latest['SYSTEM_RPT']
        return EcuState(rpt.signals['STATE']) if rpt.signals else None

    def system_report(self) -> _Latest:
        return self.latest['SYSTEM_RPT']

    def report_age(self, name: str, now: float) -> float:
        return now - self.latest[name].t

    def status(self, now: float) -> BridgeStatus:
        sysrpt = self.latest['SYSTEM_RPT'].signals
        thr = self.latest['THROTTLE_RPT'].signals
        brk = self.latest['BRAKE_RPT'].signals
        vs_age = self.report_age('VEHICLE_STATE', now)
        sys_age = self.report_age('SYSTEM_RPT', now)
        timed_out = vs_age > self.vehicle_state_timeout_s
        if timed_out and not self._timed_out:
            self.counts.report_timeouts += 1
        self._timed_out = timed_out
        state = EcuState(sysrpt['STATE']) if sysrpt else None
        reason = Reason(sysrpt['REASON']) if sysrpt and sysrpt['REASON'] in \
            Reason._value2member_map_ else None
        problems_error, problems_warn = [], []
        if timed_out:
            problems_error.append('VEHICLE_STATE timeout' + (
                f' ({vs_age * 1000:.0f} ms)' if math.isfinite(vs_age) else ' (never received)'))
        if sys_age > self.system_report_timeout_s:
            problems_error.append('SYSTEM_RPT timeout')
        if state is EcuState.FAULT:
            problems_error.append(f'ECU FAULT ({reason.name if reason else "?"})')
        if sysrpt.get('OVERRIDE'):
            problems_warn.append('driver override latched')
        if sysrpt.get('SAFE_STOP'):
            problems_warn.append('safe stop')
        if sysrpt.get('CONFLICT'):
            problems_warn.append('throttle/brake conflict')
        rejections = self.counts.bad_crc + self.counts.bad_counter + self.counts.invalid
        if rejections > self._rejections_seen:
            problems_warn.append(f'{rejections - self._rejections_seen} report frames rejected')
        self._rejections_seen = rejections
        if problems_error:
            level, message = LEVEL_ERROR, '; '.join(problems_error + problems_warn)
        elif problems_warn:
            level, message = LEVEL_WARN, '; '.join(problems_warn)
        else:
            level, message = LEVEL_OK, state.name if state is not None else 'ok'

        def ms(age: float) -> str:
            return f'{age * 1000:.1f}' if math.isfinite(age) else 'inf'

        values = {
            # empty until the first SYSTEM_RPT: supervisors treat '' as "ECU not reporting"
            'state': state.name if state is not None else '',
            'reason': reason.name if reason is not None else '',
            'enabled': str(state is EcuState.ACTIVE).lower(),
            'rx_bad_crc': str(sysrpt.get('RX_BAD_CRC', 0)),
            'rx_bad_counter': str(sysrpt.get('RX_BAD_COUNTER', 0)),
            'rx_invalid': str(sysrpt.get('RX_INVALID', 0)),
            'timeouts': str(sysrpt.get('TIMEOUTS', 0)),
            'rejects_in_a_row': str(sysrpt.get('REJECTS_IN_A_ROW', 0)),
            'override': str(bool(sysrpt.get('OVERRIDE', 0))).lower(),
            'safe_stop': str(bool(sysrpt.get('SAFE_STOP', 0))).lower(),
            'conflict': str(bool(brk.get('CONFLICT', 0))).lower(),
            'conflicts': str(brk.get('CONFLICTS', 0)),
            'pedal_cmd': f'{thr.get("PEDAL_CMD", 0.0):.3f}',
            'pedal_output': f'{thr.get("PEDAL_OUTPUT", 0.0):.3f}',
            'decel_cmd': f'{brk.get("DECEL_CMD", 0.0):.3f}',
            'decel_output': f'{brk.get("DECEL_OUTPUT", 0.0):.3f}',
            'report_age_ms': ms(vs_age),
            'system_report_age_ms': ms(sys_age),
            'report_timeouts': str(self.counts.report_timeouts),
            'bridge_rx_bad_crc': str(self.counts.bad_crc),
            'bridge_rx_bad_counter': str(self.counts.bad_counter),
            'bridge_rx_invalid': str(self.counts.invalid),
            'speed_invalid': str(self.counts.speed_invalid),
            'odom_published': str(self.counts.odom_published),
        }
        return BridgeStatus(level, message, values)
