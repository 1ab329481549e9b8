"""The CAN-to-ROS bridge's logic without ROS: report frames in, odometry samples and status out.

What a report means is the DBW profile's interpreter: eco_dbw extrapolates the 20 ms
ODOMETRY distance by the 10 ms VEHICLE_STATE speed, so the published state is never more
than one 10 ms frame old; pacmod3 integrates VEHICLE_SPEED_RPT (33 ms) from the engage
point. Either way one sample per speed frame, stamped with the frame's receipt time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import can
from eco_common.trajectory import OdomSample

from dbw_can_bridge.codec import (
    CounterCheck,
    DbwCodec,
    Decoded,
    Rejected,
    RejectReason,
    load_auth_key,
)
from dbw_can_bridge.profile_api import STATUS_COUNT_KEYS, EcuStatus
from dbw_can_bridge.profiles import load_profile
from dbw_can_bridge.protocol import EcuState

LEVEL_OK, LEVEL_WARN, LEVEL_ERROR = 0, 1, 2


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


_SAME_CLOCK_S = 0.5  # a bus timestamp this close to the node clock shares its time base


def receipt_time(msg: can.Message, now: float) -> float:
    """When the frame arrived: the bus's receive timestamp (kernel time on udp_multicast
    and socketcan, free of this thread's scheduling delay) when it is on the node's clock,
    else `now`. Under simulated ROS time the two differ and `now` is used.
    """
    stamp = msg.timestamp or 0.0
    return stamp if stamp > 0.0 and abs(now - stamp) <= _SAME_CLOCK_S else now


class BridgeCore:
    """Report frames of the DBW profile -> odometry samples and the bench's /dbw/status.

    The profile's interpreter says what each report means; the status keys are the same
    for every profile (0 or '' where a profile's reports lack the item).
    """

    def __init__(self, codec: DbwCodec | None = None, distance_offset_m: float = 0.0,
                 vehicle_state_timeout_s: float = 0.05, system_report_timeout_s: float = 0.5,
                 profile=None, start_s: float = -10.0):
        self.profile = profile if profile is not None else load_profile()
        self.codec = codec or self.profile.codec()
        self.interpreter = self.profile.interpreter(start_s)
        self.distance_offset_m = distance_offset_m
        self.vehicle_state_timeout_s = vehicle_state_timeout_s
        self.system_report_timeout_s = system_report_timeout_s
        self.counts = BridgeCounts()
        self.report_frames = tuple(self.profile.report_frames)
        self._report_ids = {self.codec.frame_id(name) for name in self.report_frames}
        self.latest: dict[str, _Latest] = {name: _Latest() for name in self.report_frames}
        self.last_system_cmd_counter: int | None = None
        self._check = CounterCheck(resync_after_s=0.5)
        self._timed_out = False
        self._rejections_seen = 0

    def on_frame(self, msg: can.Message, now: float) -> OdomSample | None:
        frame_id = msg.arbitration_id
        if msg.is_extended_id:
            return None
        if frame_id not in self._report_ids:
            if self.codec.frame_name(frame_id) == 'SYSTEM_CMD':
                # not ours to check, but the enable service continues this ID's counter
                seen = self.codec.decode(msg)
                if isinstance(seen, Decoded):
                    self.last_system_cmd_counter = seen.counter
            return None
        self.counts.rx_frames += 1
        got = self.codec.decode(msg, self._check, now)
        if isinstance(got, Rejected):
            if got.reason is RejectReason.BAD_CRC:
                self.counts.bad_crc += 1
            elif got.reason in (RejectReason.BAD_COUNTER, RejectReason.COUNTER_CONFLICT):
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
        sample = self.interpreter.on_frame(got, now, received)
        if sample is None:
            if self.interpreter.speed_invalid(got):
                self.counts.speed_invalid += 1
            return None
        self.counts.odom_published += 1
        # t: receipt of the speed frame (receipt_time); s includes the distance offset
        return OdomSample(sample.t, sample.s + self.distance_offset_m, sample.v, sample.a)

    # --------------------------------------------------------------- queries
    def ecu_status(self) -> EcuStatus | None:
        return self.interpreter.status()

    def ecu_state(self) -> EcuState | None:
        status = self.interpreter.status()
        return status.state if status is not None else None

    def system_report(self) -> _Latest:
        """The latest status frame (the ECU's heartbeat)."""
        latest = [self.latest[name] for name in self.interpreter.status_frames]
        return max(latest, key=lambda item: item.t)

    def report_age(self, name: str, now: float) -> float:
        return now - self.latest[name].t

    def motion_age(self, now: float) -> float:
        return min(self.report_age(name, now) for name in self.interpreter.motion_frames[:1])

    def status(self, now: float) -> BridgeStatus:
        ecu = self.interpreter.status()
        act = self.interpreter.actuators()
        motion = self.interpreter.motion_frames[0]
        vs_age = self.motion_age(now)
        sys_age = now - self.system_report().t
        timed_out = vs_age > self.vehicle_state_timeout_s
        if timed_out and not self._timed_out:
            self.counts.report_timeouts += 1
        self._timed_out = timed_out
        state = ecu.state if ecu is not None else None
        reason = ecu.reason if ecu is not None else None
        counts = ecu.counts if ecu is not None else {}
        problems_error, problems_warn = [], []
        if timed_out:
            problems_error.append(f'{motion} timeout' + (
                f' ({vs_age * 1000:.0f} ms)' if math.isfinite(vs_age) else ' (never received)'))
        if sys_age > self.system_report_timeout_s:
            problems_error.append(f'{self.interpreter.status_frames[0]} timeout')
        if state is EcuState.FAULT:
            problems_error.append(f'ECU FAULT ({reason.name if reason else "?"})')
        if ecu is not None and ecu.override:
            problems_warn.append('driver override latched')
        if ecu is not None and ecu.safe_stop:
            problems_warn.append('safe stop')
        if ecu is not None and ecu.conflict:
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
            # empty until the first status report: supervisors treat '' as "ECU not reporting"
            'profile': self.profile.name,
            'state': state.name if state is not None else '',
            'reason': reason.name if reason is not None else '',
            'enabled': str(state is EcuState.ACTIVE).lower(),
            **{key: str(counts.get(key, 0)) for key in STATUS_COUNT_KEYS},
            'override': str(bool(ecu is not None and ecu.override)).lower(),
            'safe_stop': str(bool(ecu is not None and ecu.safe_stop)).lower(),
            'conflict': str(bool(ecu is not None and ecu.conflict)).lower(),
            'pedal_cmd': f'{act.pedal_cmd:.3f}',
            'pedal_output': f'{act.pedal_output:.3f}',
            'decel_cmd': f'{act.decel_cmd:.3f}',
            'decel_output': f'{act.decel_output:.3f}',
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


def make_bridge_core(values, profile=None) -> BridgeCore:
    """The BridgeCore dbw_bridge_node runs, from its parameter values (the node and the
    lockstep simulator build it here). A report timeout of 0 means five of the profile's
    report periods."""
    profile = profile if profile is not None else load_profile(values['dbw_profile'])
    key = load_auth_key(values['auth_key_file']) if values['auth_key_file'] else None
    return BridgeCore(profile.codec(key), values['distance_offset_m'],
                      values['vehicle_state_timeout_s'] or profile.motion_timeout_s(),
                      values['system_report_timeout_s'] or profile.status_timeout_s(),
                      profile=profile, start_s=values['start_position_m'])
