"""dbw_ecu_sim: the simulated DBW ECU as a python-can device process (no ROS).

It wraps EcuCore with a real bus and the monotonic clock. The loop waits on the bus
until the core's next absolute deadline (a physics tick at t0 + k * 10 ms, or a delayed
report), so frames are handled the moment they arrive and the period does not drift.
"""
from __future__ import annotations

import argparse
import gc
import signal
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import can
import yaml
from eco_common.realtime import apply_own_scheduling

from dbw_can_bridge.codec import load_auth_key
from dbw_can_bridge.ecu import EcuConfig, EcuCore
from dbw_can_bridge.profiles import DEFAULT_PROFILE, UnknownProfileError, load_profile
from dbw_can_bridge.resources import package_file
from dbw_can_bridge.transport import TransportError, open_bus, resolve_transport
from dbw_can_bridge.vehicle_model import Disturbances, load_vehicle_params
from eco_common import safe_output

_TOP_KEYS = {'vehicle', 'can_interface', 'can_channel', 'status_period_s', 'dbw_profile',
             'auth_key_file', 'ecu', 'disturbances'}
_DISTURBANCE_FLAGS = {
    'extra_delay': ('extra_delay_s', float, 'extra actuator dead time, s'),
    'throttle_tau': ('throttle_tau_s', float, 'powertrain lag time constant override, s'),
    'brake_tau': ('brake_tau_s', float, 'brake lag time constant override, s'),
    'gain_error': ('gain_error', float, 'actuator gain error (0.1 = +10 %%)'),
    'speed_noise': ('speed_noise_std', float, 'speed sensor noise std, m/s'),
    'speed_bias': ('speed_bias', float, 'speed sensor bias, m/s'),
    'accel_noise': ('accel_noise_std', float, 'acceleration sensor noise std, m/s^2'),
    'accel_bias': ('accel_bias', float, 'acceleration sensor bias, m/s^2'),
    'report_drop': ('report_drop_prob', float, 'report frame drop probability'),
    'report_jitter': ('report_jitter_s', float, 'report jitter (uniform delay), s'),
}


@dataclass(frozen=True)
class SimSettings:
    vehicle: str
    can_interface: str
    can_channel: str
    status_period_s: float
    ecu: EcuConfig
    disturbances: Disturbances
    dbw_profile: str = DEFAULT_PROFILE
    auth_key_file: str = ''


def parse_args(args=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='dbw_ecu_sim', description=__doc__.splitlines()[0])
    parser.add_argument('--config', help='ECU sim YAML (default: config/ecu_sim.yaml)')
    parser.add_argument('--vehicle', help='vehicle name (config/vehicle_<name>.yaml) or YAML path')
    parser.add_argument('--interface', help='CAN interface: socketcan, udp_multicast, virtual')
    parser.add_argument('--channel', help='CAN channel (vcan0, 239.74.163.2, ...)')
    parser.add_argument('--seed', type=int, help='seed of every random disturbance')
    parser.add_argument('--dbw-profile', help='DBW profile to emulate (eco_dbw, pacmod3, ...)')
    parser.add_argument('--no-hold', action='store_true',
                        help='run the dynamics from the start (hold_until_active false)')
    parser.add_argument('--override-at', type=float, metavar='S',
                        help='assert the driver override S seconds after start')
    parser.add_argument('--duration', type=float, metavar='S',
                        help='exit after S seconds (default: run until SIGINT/SIGTERM)')
    for flag, (_, kind, text) in _DISTURBANCE_FLAGS.items():
        parser.add_argument('--' + flag.replace('_', '-'), dest=flag, type=kind, help=text)
    return parser.parse_args(args)


def settings_from_mapping(data: Mapping, source: str = 'config') -> SimSettings:
    """The simulator's settings from its nested config (config/ecu_sim.yaml's layout).

    The process (after its command-line overrides) and the lockstep simulator both build
    the ECU from here; an unknown key is an error naming `source`.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f'{source}: expected a mapping')
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ValueError(f'{source}: unknown keys {unknown}; known: {sorted(_TOP_KEYS)}')
    try:
        return SimSettings(
            vehicle=str(data.get('vehicle') or 'default'),
            can_interface=str(data.get('can_interface') or ''),
            can_channel=str(data.get('can_channel') or ''),
            status_period_s=float(data.get('status_period_s', 1.0)),
            dbw_profile=str(data.get('dbw_profile') or DEFAULT_PROFILE),
            auth_key_file=str(data.get('auth_key_file') or ''),
            ecu=EcuConfig.from_mapping(data.get('ecu') or {}),
            disturbances=Disturbances.from_mapping(data.get('disturbances') or {}))
    except (TypeError, ValueError) as err:
        raise ValueError(f'{source}: {err}') from err


def make_ecu_core(settings: SimSettings, t0: float, vehicle=None) -> EcuCore:
    """The EcuCore of the settings' profile (and key); `vehicle` overrides the named one."""
    profile = load_profile(settings.dbw_profile)
    key = load_auth_key(settings.auth_key_file) if settings.auth_key_file else None
    params = vehicle if vehicle is not None else load_vehicle_params(settings.vehicle)
    return EcuCore(params, settings.ecu, settings.disturbances, codec=profile.codec(key),
                   t0=t0, profile=profile)


def load_settings(ns: argparse.Namespace) -> SimSettings:
    path = Path(ns.config) if ns.config else package_file('config', 'ecu_sim.yaml')
    with open(path, encoding='utf-8') as handle:
        data = yaml.safe_load(handle) or {}
    if not isinstance(data, Mapping):
        raise ValueError(f'{path}: expected a mapping')
    data = dict(data)
    ecu = dict(data.get('ecu') or {})
    disturbances = dict(data.get('disturbances') or {})
    if ns.no_hold:
        ecu['hold_until_active'] = False
    if ns.override_at is not None:
        ecu['override_at_s'] = ns.override_at
    if ns.seed is not None:
        disturbances['seed'] = ns.seed
    for flag, (key, _, _) in _DISTURBANCE_FLAGS.items():
        value = getattr(ns, flag)
        if value is not None:
            disturbances[key] = value
    data.update(ecu=ecu, disturbances=disturbances)
    for key, value in (('vehicle', ns.vehicle), ('can_interface', ns.interface),
                       ('can_channel', ns.channel), ('dbw_profile', ns.dbw_profile)):
        if value:
            data[key] = value
    return settings_from_mapping(data, str(path))


class EcuSimProcess:
    def __init__(self, settings: SimSettings, bus: can.BusABC, clock=time.monotonic,
                 wall_clock=time.time):
        self.settings = settings
        self.bus = bus
        self.clock = clock
        self.wall_clock = wall_clock  # the clock of python-can's receive timestamps
        self.core = make_ecu_core(settings, clock())
        self.running = True
        self.send_errors = 0
        self.receive_errors = 0

    def status_line(self) -> str:
        core = self.core
        st = core.vehicle_state
        c = core.counts
        return (f'[dbw_ecu_sim] state={core.state.name} reason={core.reason.name} '
                f's={st.s:.2f} v={st.v:.2f} a={st.a:.2f} rx={c.rx_frames} '
                f'bad_crc={c.rx_bad_crc} bad_counter={c.rx_bad_counter} '
                f'timeouts={c.timeouts} send_errors={self.send_errors} '
                f'receive_errors={self.receive_errors} reports_dropped={c.reports_dropped}')

    def _receive(self, timeout: float) -> can.Message | None:
        try:
            return self.bus.recv(timeout=timeout)
        except (can.CanError, OSError):
            self.receive_errors += 1  # a bus hiccup must not stop the vehicle model
            time.sleep(min(0.001, max(0.0, timeout)))
            return None

    def _receipt_time(self, msg: can.Message, now: float, floor: float) -> float:
        """The frame's kernel receive time, on this process's clock.

        Frames that queued while this process was not scheduled arrived in time; judging
        them by when they were read would time out a sender that did nothing wrong.
        """
        age = self.wall_clock() - (msg.timestamp or 0.0)
        if 0.0 <= age < 1.0:
            return max(floor, now - age)
        return now

    def run(self, duration: float | None = None) -> None:
        start = self.clock()
        period = self.settings.status_period_s
        next_status = start + period if period > 0 else float('inf')
        last_step = start
        while self.running:
            deadline = self.core.next_event_time()
            now = self.clock()
            while now < deadline and self.running:
                msg = self._receive(deadline - now)
                now = self.clock()
                if msg is not None:
                    self.core.on_frame(msg, self._receipt_time(msg, now, last_step))
            # After a stall the deadline has passed before anything was read: take in every
            # frame already queued before the watchdog runs.
            while self.running:
                msg = self._receive(0.0)
                if msg is None:
                    break
                self.core.on_frame(msg, self._receipt_time(msg, self.clock(), last_step))
            now = self.clock()
            last_step = now
            for out in self.core.step(now):
                try:
                    self.bus.send(out)
                except can.CanError:
                    self.send_errors += 1  # a full queue loses that frame, not the ECU
            if now >= next_status:
                print(self.status_line(), flush=True)
                next_status += period
            if duration is not None and now - start >= duration:
                break


def main(args=None) -> int:
    # The simulated vehicle must not die because its status line cannot be written (a full
    # disk under the run directory): such lines are dropped and counted.
    safe_output.install()
    ns = parse_args(args)
    scheduling = apply_own_scheduling()  # after the imports, as every control-path process
    if scheduling:
        print(f'[dbw_ecu_sim] scheduling: {scheduling}', flush=True)
    try:
        settings = load_settings(ns)
        transport = resolve_transport(settings.can_interface, settings.can_channel)
        bus = open_bus(transport)
    except (ValueError, FileNotFoundError, TransportError, UnknownProfileError) as err:
        print(f'[dbw_ecu_sim] fatal: {err}', file=sys.stderr)
        return 2
    try:
        sim = EcuSimProcess(settings, bus)
    except (ValueError, UnknownProfileError) as err:  # AuthKeyError is a ValueError
        bus.shutdown()
        print(f'[dbw_ecu_sim] fatal: {err}', file=sys.stderr)
        return 2

    def stop(_signum, _frame):
        sim.running = False

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    print(f'[dbw_ecu_sim] profile={settings.dbw_profile} vehicle={settings.vehicle} '
          f'on {transport.describe()} '
          f'hold_until_active={settings.ecu.hold_until_active}', flush=True)
    # the start-up objects (cantools, yaml, the profile) out of every full collection
    gc.collect()
    gc.freeze()
    try:
        sim.run(ns.duration)
    finally:
        print(sim.status_line(), flush=True)
        bus.shutdown()
        safe_output.report_dropped('dbw_ecu_sim')
    return 0


if __name__ == '__main__':
    sys.exit(main())
