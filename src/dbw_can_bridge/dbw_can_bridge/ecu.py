"""The simulated drive-by-wire ECU as a pure core: frames in, frames out, simulated time.

No sockets and no wall clock: `on_frame(msg, now)` takes a received frame, `step(now)`
advances the vehicle in fixed physics ticks up to `now` and returns the reports due.
The process wrapper (ecu_sim) supplies a bus and the clock; tests supply simulated time.

The CAN side is the DBW profile's `EcuPort` (which frames mean what, which reports go
out); the state machine, the vehicle model, the safe stop and the driver are shared by
every profile. The core emulates the profile it is given (`EcuCore(..., profile=...)`)
and never loads one itself: the profile registry imports the profiles, and the profiles
import this package's lower modules (protocol, profile_api, codec, vehicle_model), so a
registry lookup from here would close a circle (ecu -> profiles -> pacmod3 -> ecu). The
rules below are the bench profile's (eco_dbw); pacmod3 documents its own.

Safety rules (after production DBW systems, see docs/packages/dbw_can_bridge.md):
- MANUAL -> READY on a valid THROTTLE_CMD/BRAKE_CMD with ENABLE=0, or on a CLEAR.
- READY -> ACTIVE only on SYSTEM_CMD ENABLE with zero pedal, fresh commands, no override.
- ACTIVE disengages (to READY, braking to a stop) on a command timeout, a bad CRC, a
  repeated or skipped counter, an invalid frame, or a disable; to MANUAL on an override.
- `fault_after_rejections` rejected input frames in a row latch FAULT; CLEAR, then a
  separate enable, recovers. A counter conflict (a repeated or stale freshness value: a
  second command stream) or a failed MAC latches FAULT at once; a CLEAR is refused until
  `conflict_hold_s` has passed without a conflict.
- On any disengage or fault the throttle request is cut to zero at once (and what is
  still in the powertrain's dead time with it); the brake then stops the car.
- Throttle and brake at once: the brake wins and the event is flagged.
"""
from __future__ import annotations

import heapq
import math
import random
from dataclasses import dataclass, field, fields

import can
from eco_common.dataclass_mapping import dataclass_from_mapping

from dbw_can_bridge import protocol as p
from dbw_can_bridge.codec import (
    CounterCheck,
    DbwCodec,
    Decoded,
    Rejected,
    RejectReason,
    RollingCounter,
)
from dbw_can_bridge.profile_api import DbwProfile
from dbw_can_bridge.protocol import DriveMode, EcuState, Reason, Request
from dbw_can_bridge.vehicle_model import (
    STANDSTILL_SPEED,
    Disturbances,
    LongitudinalVehicle,
    VehicleParams,
    VehicleState,
)

_EPS = 1e-9
AUTH_FAILURE_ACTIONS = ('fault', 'reject')


@dataclass(frozen=True)
class EcuConfig:
    command_timeout_s: float = p.COMMAND_TIMEOUT_S
    system_cmd_timeout_s: float = p.SYSTEM_CMD_TIMEOUT_S
    require_system_heartbeat: bool = False  # also time out on a silent SYSTEM_CMD
    fault_after_rejections: int = 3  # rejected input frames in a row that latch FAULT
    safe_stop_decel: float = 2.0  # m/s^2, limit of the vehicle deceleration in a safe stop
    safe_stop_jerk: float = 4.0  # m/s^3, brake ramp-up rate of a safe stop
    conflict_hold_s: float = 1.0  # a CLEAR is refused this long after a counter conflict
    auth_failure: str = 'fault'  # a failed MAC: 'fault' latches FAULT, 'reject' drops it
    standstill_hold_decel: float = 2.0  # m/s^2 of brake that holds the stopped car
    hold_until_active: bool = True  # freeze the car at (s0, v0) until first ACTIVE
    physics_dt_s: float = 0.01
    s0: float = -10.0
    v0: float = 5.0
    driver_speed_gain: float = 0.5  # 1/s, the simulated driver's speed-hold gain
    driver_max_accel: float = 1.0  # m/s^2, the simulated driver's gentlest-correction limit
    override_at_s: float | None = None  # assert the driver override this long after start
    max_report_lag_s: float = 0.05  # reports later than this (a stalled host) are dropped

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f'ECU {f.name} must be finite')
        positive = ('command_timeout_s', 'system_cmd_timeout_s', 'safe_stop_decel',
                    'safe_stop_jerk', 'physics_dt_s', 'max_report_lag_s')
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f'ECU {name} must be > 0')
        if self.fault_after_rejections < 1:
            raise ValueError('ECU fault_after_rejections must be >= 1')
        if self.standstill_hold_decel < 0 or self.driver_speed_gain < 0 \
                or self.conflict_hold_s < 0:
            raise ValueError('ECU standstill_hold_decel, driver_speed_gain and '
                             'conflict_hold_s must be >= 0')
        if self.auth_failure not in AUTH_FAILURE_ACTIONS:
            raise ValueError(f'ECU auth_failure {self.auth_failure!r}; known: '
                             f'{", ".join(AUTH_FAILURE_ACTIONS)}')

    @classmethod
    def from_mapping(cls, data) -> EcuConfig:
        return dataclass_from_mapping(cls, data, 'ECU')


@dataclass
class EcuCounts:
    rx_frames: int = 0
    rx_bad_crc: int = 0
    rx_bad_counter: int = 0
    rx_invalid: int = 0  # bad DLC or out-of-range signals
    rx_conflicts: int = 0  # repeated or stale freshness values (a second stream)
    rx_bad_mac: int = 0
    rx_ignored: int = 0  # frames on IDs the ECU does not listen to
    timeouts: int = 0
    conflicts: int = 0
    rejects_in_a_row: int = 0
    enable_rejections: int = 0
    reports_dropped: int = 0


@dataclass(frozen=True)
class CommandSample:
    t: float
    value: float
    enable: bool


@dataclass
class _Command:
    t: float = -math.inf
    value: float = 0.0
    enable: bool = False


@dataclass
class _IdFlags:
    bad_crc: bool = False
    bad_counter: bool = False


@dataclass(order=True)
class _Pending:
    release_t: float
    seq: int
    msg: can.Message = field(compare=False)


class EcuCore:
    """The ECU emulating `profile` (required: load it by name with
    `dbw_can_bridge.profiles.load_profile`, as `ecu_sim.make_ecu_core` does); `codec`
    defaults to the profile's."""

    def __init__(self, vehicle_params: VehicleParams, config: EcuConfig | None = None,
                 disturbances: Disturbances | None = None, codec: DbwCodec | None = None,
                 t0: float = 0.0, *, profile: DbwProfile):
        if not isinstance(profile, DbwProfile):
            raise TypeError('EcuCore needs a DbwProfile (dbw_can_bridge.profiles.load_profile'
                            f'(name)), got {profile!r}')
        self.config = config or EcuConfig()
        self.disturbances = disturbances or Disturbances()
        self.profile = profile
        self.codec = codec or self.profile.codec()
        self.port = self.profile.ecu_port(self.codec)
        cfg = self.config
        self.vehicle = LongitudinalVehicle(vehicle_params, self.disturbances, cfg.s0, cfg.v0, t0)
        self.t0 = t0
        self.state = EcuState.MANUAL
        self.reason = Reason.NONE
        self.counts = EcuCounts()
        self.override_input = False
        self.override_latched = False
        self.safe_stop = False
        self.held = cfg.hold_until_active
        self.conflict = False
        self.last_enable_rejection = ''
        self.throttle_request = 0.0
        self.brake_request = 0.0
        self.drive_mode = DriveMode.DRIVER
        self._driver_speed = cfg.v0
        self._throttle = _Command()
        self._brake = _Command()
        self._system_t = -math.inf
        self._last_conflict_t = -math.inf
        self._flags = {fid: _IdFlags() for fid in self.port.input_ids}
        self._counter_check = CounterCheck(resync_after_s=self.port.counter_resync_s(self))
        self._override_at_done = cfg.override_at_s is None
        self._rng = random.Random(self.disturbances.seed)
        dt = cfg.physics_dt_s
        self._next_tick = t0 + dt
        periods = self.port.report_periods_s
        self._report_due = {name: t0 + period for name, period in periods.items()}
        self._report_counters = {name: RollingCounter() for name in periods}
        self._pending: list[_Pending] = []
        self._seq = 0

    # ----------------------------------------------------------------- inputs
    def on_frame(self, msg: can.Message, now: float) -> Decoded | Rejected | None:
        """Handle one received frame; returns what the codec made of it (None: not ours)."""
        if msg.arbitration_id not in self.port.input_ids or msg.is_extended_id:
            self.counts.rx_ignored += 1
            return None
        self.counts.rx_frames += 1
        return self.port.on_frame(self, msg, now)

    def decode_input(self, msg: can.Message, now: float) -> Decoded | Rejected:
        """The codec's verdict with this ECU's counter check (for ports)."""
        return self.codec.decode(msg, self._counter_check, now)

    def flags(self, frame_id: int) -> _IdFlags:
        return self._flags.setdefault(frame_id, _IdFlags())

    def command(self, actuator: str, now: float, value: float, enable: bool) -> None:
        """A valid pedal command in bench units: 'throttle' % or 'brake' m/s²."""
        command = _Command(now, float(value), bool(enable))
        if actuator == 'throttle':
            self._throttle = command
        else:
            self._brake = command

    def system_seen(self, now: float) -> None:
        self._system_t = now

    def mark_ready(self) -> None:
        """A controller is present: MANUAL -> READY (not while an override is latched)."""
        if self.state is EcuState.MANUAL and not self.override_latched:
            self.state = EcuState.READY

    def request_enable(self, now: float) -> None:
        self._try_enable(now)

    def request_disable(self, reason: Reason = Reason.DISABLE_CMD) -> None:
        if self.state is EcuState.ACTIVE:
            self._disengage(reason)

    def clear(self, now: float) -> None:
        if now - self._last_conflict_t < self.config.conflict_hold_s:
            self._event(Reason.CLEAR_REJECTED)  # a second stream is (was just) on the bus
            return
        self._clear()

    def valid_frame(self, frame_id: int) -> None:
        """A valid input frame: the run of rejections ends, the frame's flags clear."""
        self.counts.rejects_in_a_row = 0
        self._flags[frame_id] = _IdFlags()

    def reject(self, reason: Reason, now: float, disengage: bool = True,
               fault_now: bool = False) -> None:
        """A rejected input frame: disengage, and FAULT at once or after the limit."""
        self.counts.rejects_in_a_row += 1
        if reason is Reason.COUNTER_CONFLICT:
            self.counts.rx_conflicts += 1
            self._last_conflict_t = now
        if disengage:
            self._disengage(reason)
        if fault_now or self.counts.rejects_in_a_row >= self.config.fault_after_rejections:
            self._fault(reason)
        else:
            self._event(reason)

    def set_override(self, asserted: bool) -> None:
        """The driver-override input (pedal or steering-torque sensor stand-in); it latches."""
        self.override_input = asserted
        if not asserted:
            return  # releasing does not unlatch: that needs a CLEAR
        newly = not self.override_latched
        self.override_latched = True
        if self.state in (EcuState.ACTIVE, EcuState.READY):
            self.state = EcuState.MANUAL
        self.safe_stop = False  # the driver has the vehicle now
        if newly:
            self._event(Reason.OVERRIDE)

    def _on_rejected(self, rejected: Rejected) -> None:
        flags = self._flags[rejected.frame_id]
        if rejected.reason is RejectReason.BAD_CRC:
            self.counts.rx_bad_crc += 1
            flags.bad_crc = True
            reason = Reason.BAD_CRC
        elif rejected.reason is RejectReason.BAD_COUNTER:
            self.counts.rx_bad_counter += 1
            flags.bad_counter = True
            reason = Reason.BAD_COUNTER
        else:
            self.counts.rx_invalid += 1
            reason = Reason.INVALID_FRAME
        self.counts.rejects_in_a_row += 1
        self._disengage(reason)
        if self.counts.rejects_in_a_row >= self.config.fault_after_rejections:
            self._fault(reason)
        else:
            self._event(reason)

    def _on_valid(self, frame: Decoded, now: float) -> None:
        self.counts.rejects_in_a_row = 0
        self._flags[frame.frame_id] = _IdFlags()
        sig = frame.signals
        if frame.frame_id in (p.THROTTLE_CMD, p.BRAKE_CMD):
            value = sig['PEDAL_CMD'] if frame.frame_id == p.THROTTLE_CMD else sig['DECEL_CMD']
            command = _Command(now, float(value), bool(sig['ENABLE']))
            if frame.frame_id == p.THROTTLE_CMD:
                self._throttle = command
            else:
                self._brake = command
            if sig['CLEAR']:
                self._clear()
            elif not command.enable and self.state is EcuState.MANUAL \
                    and not self.override_latched:
                self.state = EcuState.READY
        elif frame.frame_id == p.SYSTEM_CMD:
            self._system_t = now
            if sig['CLEAR']:
                self._clear()  # an enable in the same frame is ignored: it must be separate
            elif sig['REQUEST'] == Request.ENABLE:
                self._try_enable(now)
            elif sig['REQUEST'] == Request.DISABLE and self.state is EcuState.ACTIVE:
                self._disengage(Reason.DISABLE_CMD)
        elif frame.frame_id == p.DRIVER_OVERRIDE_TEST:
            self.set_override(bool(sig['OVERRIDE']))

    def _clear(self) -> None:
        cleared = False
        if self.override_latched and not self.override_input:
            self.override_latched = False
            cleared = True
        if self.state is EcuState.FAULT or \
                (self.state is EcuState.MANUAL and not self.override_latched):
            self.state = EcuState.MANUAL if self.override_latched else EcuState.READY
            cleared = True
        self.counts.rejects_in_a_row = 0
        if cleared:
            self._event(Reason.CLEARED)

    def enable_problem(self, now: float) -> str | None:
        """Why an enable would be refused now, or None."""
        if self.override_latched or self.override_input:
            return 'driver override latched (needs a CLEAR once released)'
        if self.state is not EcuState.READY:
            return f'state is {self.state.name}, enable needs READY'
        timeout = self.config.command_timeout_s
        if now - self._throttle.t > timeout or now - self._brake.t > timeout:
            return 'no fresh THROTTLE_CMD and BRAKE_CMD'
        if self._throttle.value != 0.0:
            return f'pedal command {self._throttle.value} % is not zero'
        return None

    def _try_enable(self, now: float) -> None:
        if self.state is EcuState.ACTIVE:
            return  # a repeated enable is a no-op
        problem = self.enable_problem(now)
        if problem:
            self.last_enable_rejection = problem
            self.counts.enable_rejections += 1
            self._event(Reason.ENABLE_REJECTED)
            return
        self.state = EcuState.ACTIVE
        self.safe_stop = False
        self.held = False
        self._event(Reason.NONE)

    def _disengage(self, reason: Reason) -> None:
        if self.state is not EcuState.ACTIVE:
            return
        self.state = EcuState.READY
        self.safe_stop = True
        self._cut_throttle()
        if reason is Reason.TIMEOUT:
            self.counts.timeouts += 1
        self._event(reason)

    def _fault(self, reason: Reason) -> None:
        self._disengage(reason)
        self.state = EcuState.FAULT
        self._cut_throttle()
        self._event(reason)

    def _cut_throttle(self) -> None:
        """Throttle request to zero now: the by-wire output is cut, so a request still in
        the powertrain's dead time (the last, possibly injected, command) never lands."""
        self.throttle_request = 0.0
        self._throttle = _Command(self._throttle.t, 0.0, False)
        self.vehicle.powertrain.cut()

    def _event(self, reason: Reason) -> None:
        self.reason = reason

    # ------------------------------------------------------------------- time
    def step(self, now: float) -> list[can.Message]:
        """Advance to `now` in physics ticks; return the reports released by then."""
        while self._next_tick <= now + _EPS:
            self._tick(self._next_tick)
            self._next_tick += self.config.physics_dt_s
        self._watchdog(now)
        due: dict[int, _Pending] = {}
        while self._pending and self._pending[0].release_t <= now + _EPS:
            item = heapq.heappop(self._pending)
            if now - item.release_t > self.config.max_report_lag_s:
                self.counts.reports_dropped += 1
                continue
            if item.msg.arbitration_id in due:
                # catching up after a stall: a burst of one ID's old values would show
                # receivers several samples at one instant; only the newest goes out
                self.counts.reports_dropped += 1
            due[item.msg.arbitration_id] = item
        return [item.msg for item in sorted(due.values())]

    def next_event_time(self) -> float:
        """When `step` next has something to do (a physics tick or a delayed report)."""
        if self._pending:
            return min(self._next_tick, self._pending[0].release_t)
        return self._next_tick

    def _watchdog(self, t: float) -> None:
        if self.state is not EcuState.ACTIVE:
            return
        cfg = self.config
        stale = (t - self._throttle.t > cfg.command_timeout_s + _EPS
                 or t - self._brake.t > cfg.command_timeout_s + _EPS
                 or (cfg.require_system_heartbeat
                     and t - self._system_t > cfg.system_cmd_timeout_s + _EPS))
        if stale:
            self._disengage(Reason.TIMEOUT)

    def _tick(self, t: float) -> None:
        cfg = self.config
        if not self._override_at_done and t - self.t0 >= cfg.override_at_s - _EPS:
            self._override_at_done = True
            self.set_override(True)
        self._watchdog(t)
        dt = cfg.physics_dt_s
        if self.held:
            self.vehicle.reset(cfg.s0, cfg.v0, t)
            self.drive_mode = DriveMode.DRIVER
            self.throttle_request = self.vehicle.cruise_throttle()
            self.brake_request = 0.0
        else:
            self._update_requests(dt)
            self.vehicle.step(dt, self.throttle_request, self.brake_request)
        self._schedule_reports(t)

    def _mode(self) -> DriveMode:
        if self.state is EcuState.ACTIVE:
            return DriveMode.DBW
        return DriveMode.SAFE_STOP if self.safe_stop else DriveMode.DRIVER

    def _update_requests(self, dt: float) -> None:
        mode = self._mode()
        if mode is DriveMode.DRIVER and self.drive_mode is not DriveMode.DRIVER:
            self._driver_speed = max(self.vehicle.state.v, 0.0)
        self.drive_mode = mode
        conflict = False
        if mode is DriveMode.DBW:
            throttle = self._throttle.value if self._throttle.enable else 0.0
            brake = self._brake.value if self._brake.enable else 0.0
            if throttle > 0.0 and brake > 0.0:
                conflict, throttle = True, 0.0  # the brake wins
        elif mode is DriveMode.SAFE_STOP:
            throttle, brake = self._safe_stop_requests(dt)
        else:
            throttle, brake = self._driver_requests()
        if conflict and not self.conflict:
            self.counts.conflicts += 1
            self._event(Reason.CONFLICT)
        self.conflict = conflict
        self.throttle_request, self.brake_request = throttle, brake

    def _safe_stop_requests(self, dt: float) -> tuple[float, float]:
        cfg = self.config
        vehicle = self.vehicle
        st = vehicle.state
        throttle = 0.0  # cut, never ramped from the last request
        if st.v > STANDSTILL_SPEED:
            # brake only what the resistances do not already provide, so the total
            # deceleration stays within safe_stop_decel
            resist = vehicle.params.resistance_force(st.v, st.s) / vehicle.params.effective_mass
            target = max(0.0, cfg.safe_stop_decel - resist)
        else:
            target = cfg.standstill_hold_decel
        ramped = self.brake_request + cfg.safe_stop_jerk * dt
        return throttle, min(target, ramped)

    def _driver_requests(self) -> tuple[float, float]:
        cfg = self.config
        params = self.vehicle.params
        st = self.vehicle.state
        accel = cfg.driver_speed_gain * (self._driver_speed - st.v)
        accel = min(max(accel, -cfg.driver_max_accel), cfg.driver_max_accel)
        if self._driver_speed <= STANDSTILL_SPEED and st.v <= 0.1:
            return 0.0, cfg.standstill_hold_decel  # a stopped driver keeps the brake on
        force = params.resistance_force(max(st.v, 0.0), st.s) + params.effective_mass * accel
        if force >= 0.0:
            return params.throttle_for_force(force, st.v), 0.0
        return 0.0, min(-force / params.effective_mass, params.max_brake_decel)

    # ---------------------------------------------------------------- reports
    def _schedule_reports(self, t: float) -> None:
        d = self.disturbances
        for name, period in self.port.report_periods_s.items():
            if t + _EPS < self._report_due[name]:
                continue
            self._report_due[name] += period
            if self._report_due[name] <= t:  # fell behind: skip, do not burst
                self._report_due[name] = t + period
            counter = self._report_counters[name].next()
            if d.report_drop_prob > 0 and self._rng.random() < d.report_drop_prob:
                self.counts.reports_dropped += 1
                continue
            release = t + (self._rng.uniform(0.0, d.report_jitter_s) if d.report_jitter_s else 0.0)
            msg = self.codec.encode(name, self.port.report_signals(self, name), counter,
                                    timestamp=release)
            self._seq += 1
            heapq.heappush(self._pending, _Pending(release, self._seq, msg))

    def clip(self, frame: str, signal: str, value: float) -> float:
        lo, hi = self.codec.signal_range(frame, signal)
        return min(max(value, lo), hi)

    def command_timed_out(self, actuator: str) -> bool:
        cmd = self._throttle if actuator == 'throttle' else self._brake
        return self.vehicle.state.t - cmd.t > self.config.command_timeout_s

    def measured_speed_accel(self) -> tuple[float, float]:
        """The speed and acceleration sensors: truth plus the configured bias and noise."""
        d = self.disturbances
        st = self.vehicle.state
        speed = st.v + d.speed_bias + (self._rng.gauss(0.0, d.speed_noise_std)
                                       if d.speed_noise_std else 0.0)
        accel = st.a + d.accel_bias + (self._rng.gauss(0.0, d.accel_noise_std)
                                       if d.accel_noise_std else 0.0)
        return speed, accel

    @property
    def throttle_command(self) -> CommandSample:
        """The last accepted THROTTLE_CMD (t = -inf before the first)."""
        return CommandSample(self._throttle.t, self._throttle.value, self._throttle.enable)

    @property
    def brake_command(self) -> CommandSample:
        return CommandSample(self._brake.t, self._brake.value, self._brake.enable)

    def applied_command(self, actuator: str) -> float:
        """The 'throttle' (%) or 'brake' (m/s²) request the ECU applies by wire now, which
        is what every report states as the command: the accepted command while ACTIVE
        (throttle 0 while the brake wins a conflict), the safe stop's own brake once
        disengaged, 0 when the driver has the vehicle. Never what was last asked: after a
        FAULT an injected 80 % is not in force, and a report saying so would lie."""
        if self.held or self.drive_mode is DriveMode.DRIVER:
            return 0.0
        return self.throttle_request if actuator == 'throttle' else self.brake_request

    @property
    def vehicle_state(self) -> VehicleState:
        return self.vehicle.state
