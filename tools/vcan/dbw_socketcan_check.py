"""dbw_socketcan_check: the ROS-free DBW path over one CAN bus, between separate processes.

`make vcan-test` runs it in a QEMU guest on a real SocketCAN vcan0; the normal test suite
runs it on the host over python-can's udp_multicast in a private network namespace
(tests/test_dbw_socketcan_check.py). Nothing of the protocol is reimplemented here: the
processes compose the same cores as the nodes do.

- ECU process: dbw_can_bridge.ecu_sim.EcuSimProcess (EcuCore and the vehicle model) with
  config/ecu_sim.yaml, its command watchdog scaled by the measured slowdown factor.
- Tracker process: eco_control_pkg's command path (EnableHandshake, CommandFrames with the
  codec's counters, the state freshness rule of eco_control_pkg.safety) and the bridge's
  report decoding (dbw_can_bridge.bridge_core.make_bridge_core), as eco_tracker_node and
  dbw_bridge_node compose them. It plays the scenarios and judges them from the reports:
  1. engage (MANUAL -> READY -> ACTIVE), drive on a fixed pedal, disengage (DISABLE_CMD);
  2. a bad-CRC THROTTLE_CMD while ACTIVE: rejected (ECU rx_bad_crc +1, reason BAD_CRC);
  3. a watchdog trip: commands stop while ACTIVE, the ECU disengages with reason TIMEOUT
     no earlier than its (scaled) command timeout.
- Throughput: a source process sends --frames numbered frames, paced, to a sink process
  whose SO_RCVBUF is sized for them; the sink counts them by sequence number.

Every receiving socket's kernel drop count (SO_MEMINFO's SK_MEMINFO_DROPS, the counter
SO_RXQ_OVFL reports) and, on SocketCAN, the interface's rx/tx dropped counters are read;
any drop, gap or rejected frame that should not be there fails the check. The last line
of output is `ECO_VCAN_RESULT {json}` with verdict PASS or FAIL; the exit status is 0 only
on PASS.

The slowdown factor is this machine's time for a fixed codec workload divided by the
host's (--calibration FILE, written by `--calibrate`); 1.0 without a file.
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import socket
import struct
import sys
import threading
import time
from dataclasses import asdict, replace
from pathlib import Path

import can
import yaml
from dbw_can_bridge.bridge_core import make_bridge_core
from dbw_can_bridge.codec import CounterCheck
from dbw_can_bridge.ecu_sim import EcuSimProcess, settings_from_mapping
from dbw_can_bridge.profile_api import CommandIntent
from dbw_can_bridge.profiles import load_profile
from dbw_can_bridge.protocol import COMMAND_TIMEOUT_S, EcuState, Reason
from dbw_can_bridge.resources import package_file
from dbw_can_bridge.transport import CanTransport, open_bus, resolve_transport
from eco_control_pkg.frames import CommandFrames
from eco_control_pkg.handshake import EnableHandshake, Phase
from eco_control_pkg.safety import SafetyLimits, is_stale

MARKER = 'ECO_VCAN_RESULT'
PROFILE = 'eco_dbw'
TICK_S = 0.02  # the tracker's command period (THROTTLE_CMD / BRAKE_CMD at 50 Hz)
THROUGHPUT_ID = 0x7F0  # not an ID of the DBW profile
SO_MEMINFO = getattr(socket, 'SO_MEMINFO', 55)  # Linux >= 4.12
SK_MEMINFO_RCVBUF, SK_MEMINFO_DROPS = 1, 8
SK_MEMINFO_VARS = 9
RCVBUF_BYTES = 8 * 1024 * 1024  # the kernel doubles it (bookkeeping), capped by rmem_max


def log(*parts) -> None:
    print('[dbw_socketcan_check]', *parts, flush=True)


# --------------------------------------------------------------------------- sockets

def _dup_socket(bus: can.BusABC) -> socket.socket | None:
    try:
        return socket.socket(fileno=os.dup(bus.fileno()))
    except (NotImplementedError, OSError, ValueError):
        return None  # python-can's virtual bus has no socket


def size_receive_buffer(bus: can.BusABC, size: int = RCVBUF_BYTES) -> int:
    """Ask for a receive buffer of `size` bytes; returns what the kernel granted (0: none)."""
    sock = _dup_socket(bus)
    if sock is None:
        return 0
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)
        return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    finally:
        sock.close()


def receive_buffer(bus: can.BusABC) -> int:
    """The socket's SO_RCVBUF as the kernel reports it (0: no socket)."""
    sock = _dup_socket(bus)
    if sock is None:
        return 0
    try:
        return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    finally:
        sock.close()


def kernel_drops(bus: can.BusABC) -> int | None:
    """Frames the kernel dropped at this socket's receive queue (sk_drops), None if unknown."""
    sock = _dup_socket(bus)
    if sock is None:
        return None
    try:
        raw = sock.getsockopt(socket.SOL_SOCKET, SO_MEMINFO, 4 * SK_MEMINFO_VARS)
        return struct.unpack(f'{SK_MEMINFO_VARS}I', raw[:4 * SK_MEMINFO_VARS])[SK_MEMINFO_DROPS]
    except OSError:
        return None
    finally:
        sock.close()


def interface_drops(transport: CanTransport) -> dict:
    """The SocketCAN interface's drop counters (vcan drops there, not at the socket)."""
    if transport.interface != 'socketcan':
        return {}
    base = Path('/sys/class/net', transport.channel, 'statistics')
    out = {}
    for name in ('rx_dropped', 'tx_dropped', 'rx_packets', 'tx_packets'):
        try:
            out[name] = int((base / name).read_text())
        except (OSError, ValueError):
            pass
    return out


def rmem_max() -> int | None:
    try:
        return int(Path('/proc/sys/net/core/rmem_max').read_text())
    except (OSError, ValueError):
        return None


# --------------------------------------------------------------------------- slowdown

def calibration_workload(rounds: int = 400) -> float:
    """Seconds for a fixed codec workload (encode, commit, decode of command frames)."""
    profile = load_profile(PROFILE)
    codec = profile.codec()
    frames = CommandFrames(codec, profile)
    check = CounterCheck()
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        for i in range(rounds):
            for msg in frames.frames(CommandIntent(float(i % 50), 0.0, True)):
                frames.commit(msg)
                codec.decode(msg, check, 0.0)
        best = min(best, time.perf_counter() - start)
    return best


def slowdown_factor(calibration: str | None) -> tuple[float, float, float | None]:
    """(factor >= 1, this machine's workload seconds, the host's or None)."""
    here = calibration_workload()
    if not calibration:
        return 1.0, here, None
    host = float(json.loads(Path(calibration).read_text())['workload_s'])
    return max(1.0, here / host), here, host


# --------------------------------------------------------------------------- ECU process

def ecu_settings(scale: float, transport: CanTransport):
    path = package_file('config', 'ecu_sim.yaml')
    data = dict(yaml.safe_load(path.read_text(encoding='utf-8')) or {})
    settings = settings_from_mapping(data, str(path))
    ecu = replace(settings.ecu,
                  command_timeout_s=settings.ecu.command_timeout_s * scale,
                  system_cmd_timeout_s=settings.ecu.system_cmd_timeout_s * scale,
                  max_report_lag_s=settings.ecu.max_report_lag_s * scale)
    return replace(settings, ecu=ecu, status_period_s=0.0, dbw_profile=PROFILE,
                   can_interface=transport.interface, can_channel=transport.channel)


def run_ecu(transport: CanTransport, scale: float, ready, stop, tracker_done, conn) -> None:
    try:
        bus = open_bus(transport)
        rcvbuf = size_receive_buffer(bus)
        sim = EcuSimProcess(ecu_settings(scale, transport), bus)

        dropped_at_tracker_end = []

        def watch():
            tracker_done.wait()
            dropped_at_tracker_end.append(sim.core.counts.reports_dropped)
            stop.wait()
            sim.running = False

        threading.Thread(target=watch, daemon=True).start()
        ready.set()
        sim.run()
        core = sim.core
        result = {'counts': asdict(core.counts), 'state': core.state.name,
                  'reason': core.reason.name, 's': core.vehicle_state.s,
                  'v': core.vehicle_state.v, 'send_errors': sim.send_errors,
                  'receive_errors': sim.receive_errors, 'kernel_drops': kernel_drops(bus),
                  'rcvbuf': rcvbuf, 'reports_dropped_at_tracker_end':
                  dropped_at_tracker_end[0] if dropped_at_tracker_end else None,
                  'command_timeout_s': sim.settings.ecu.command_timeout_s}
        bus.shutdown()
    except Exception as err:  # noqa: BLE001 - reported to the parent, which fails
        result = {'error': f'{type(err).__name__}: {err}'}
    conn.send(result)
    conn.close()


# --------------------------------------------------------------------------- tracker process

class Tracker:
    """The tracker's CAN side without ROS: handshake, command frames, report decoding."""

    def __init__(self, bus: can.BusABC, scale: float):
        self.bus = bus
        self.scale = scale
        self.profile = load_profile(PROFILE)
        self.codec = self.profile.codec()
        self.frames = CommandFrames(self.codec, self.profile)
        self.bridge = make_bridge_core({
            'dbw_profile': PROFILE, 'auth_key_file': '', 'distance_offset_m': 0.0,
            'vehicle_state_timeout_s': 0.0, 'system_report_timeout_s': 0.0,
            'start_position_m': -10.0}, self.profile)
        self.status_frames = set(self.bridge.interpreter.status_frames)
        self.state_timeout_s = SafetyLimits().state_timeout_s * scale
        self.handshake = self.new_handshake()
        self.state = None  # the latest odometry sample and its receipt time
        self.state_t: float | None = None
        self.ecu = None  # the latest EcuStatus
        self.ecu_t = -math.inf
        self.transitions: list[tuple[float, str, str]] = []  # (t, state, reason)
        self.sent = 0
        self.received = 0
        self.last_counter: dict[str, int] = {}
        self.report_gaps = 0  # report frames missing by counter (ECU-dropped or lost)
        self.send_errors = 0
        self.last_command_t = -math.inf
        self.t0 = time.monotonic()

    def new_handshake(self) -> EnableHandshake:
        return EnableHandshake(report_timeout_s=0.5 * self.scale)

    def now(self) -> float:
        return time.monotonic()

    def pump(self, until: float) -> None:
        """Read and decode every frame until the monotonic time `until`."""
        while True:
            remaining = until - self.now()
            msg = self.bus.recv(timeout=max(0.0, remaining))
            if msg is None:
                if remaining <= 0:
                    return
                continue
            now = self.now()
            self.received += 1
            self._count_gaps(msg)
            sample = self.bridge.on_frame(msg, now)
            if sample is not None:
                self.state, self.state_t = sample, now
            if self.codec.frame_name(msg.arbitration_id) in self.status_frames:
                status = self.bridge.ecu_status()
                if status is not None:
                    self.ecu, self.ecu_t = status, now
                    self.handshake.on_system_report(status.state, status.reason, now)
                    last = self.transitions[-1][1:] if self.transitions else None
                    if last != (status.state.name, status.reason.name):
                        self.transitions.append(
                            (round(now - self.t0, 3), status.state.name, status.reason.name))

    def _count_gaps(self, msg: can.Message) -> None:
        """Report frames missing by their COUNTER (bits 48..51 of every eco_dbw frame)."""
        name = self.codec.frame_name(msg.arbitration_id)
        if name not in self.bridge.report_frames or len(msg.data) < 8:
            return
        counter = msg.data[6] & 0x0F
        last = self.last_counter.get(name)
        if last is None:  # the layout assumption, checked once per ID against the codec
            decoded = self.codec.decode(msg)
            if getattr(decoded, 'counter', counter) % 16 != counter:
                raise RuntimeError(f'{name}: COUNTER is not at bits 48..51')
        else:
            self.report_gaps += (counter - last - 1) % 16
        self.last_counter[name] = counter

    def send(self, msg: can.Message) -> bool:
        try:
            self.bus.send(msg, timeout=1.0)
        except can.CanError:
            self.send_errors += 1
            return False
        self.frames.commit(msg)
        self.sent += 1
        return True

    def tick(self, throttle: float = 0.0, brake: float = 0.0) -> None:
        """One control step: the handshake's system request and the pedal frames."""
        now = self.now()
        hs = self.handshake
        hs.check_timeout(now)
        fresh = not is_stale(now, self.state_t, self.state_timeout_s)
        system = hs.system_command(now, may_enable=fresh)
        enabled = hs.pedals_enabled
        intent = CommandIntent(throttle if enabled else 0.0, brake if enabled else 0.0,
                               enabled, engaging=hs.phase is Phase.ENGAGING and fresh,
                               request=system.request if system is not None else None,
                               clear=system.clear if system is not None else False)
        for msg in self.frames.frames(intent):
            self.send(msg)
        self.last_command_t = self.now()

    def run_ticks(self, seconds: float, until=None, **pedals) -> bool:
        """Tick every TICK_S for `seconds` or until `until()` is true (returns True then)."""
        end = self.now() + seconds
        next_tick = self.now()
        while self.now() < end:
            self.tick(**pedals)
            next_tick += TICK_S
            self.pump(max(next_tick, self.now()))
            if until is not None and until():
                return True
        return until is None

    def ecu_is(self, state: EcuState, reason: Reason | None = None) -> bool:
        return self.ecu is not None and self.ecu.state is state and (
            reason is None or self.ecu.reason is reason)

    def ecu_output(self) -> str:
        return f'{self.bridge.interpreter.actuators().pedal_output:.1f} %'

    def wait_for_ecu(self, budget_s: float) -> bool:
        """Listen without sending until the ECU's first status report."""
        end = self.now() + budget_s
        while self.ecu is None and self.now() < end:
            self.pump(self.now() + 0.05)
        return self.ecu is not None

    def ecu_count(self, key: str) -> int:
        return int(self.ecu.counts.get(key, 0)) if self.ecu is not None else 0

    def engage(self, budget_s: float) -> bool:
        self.handshake = self.new_handshake()
        return self.run_ticks(budget_s, until=lambda: self.handshake.phase is Phase.ACTIVE
                              and self.ecu_is(EcuState.ACTIVE))


def scenario(tracker: Tracker, drive_s: float) -> dict:
    """The three DBW scenarios; each check is a (name, passed, detail) row."""
    checks = []
    scale = tracker.scale
    budget = 5.0 + 2.0 * scale  # engaging takes a few SYSTEM_RPT periods

    def check(name, passed, detail=''):
        checks.append({'name': name, 'pass': bool(passed), 'detail': detail})
        log(f'{"PASS" if passed else "FAIL"} {name} {detail}')
        return passed

    # 1. engage -> drive -> disengage
    if not check('ECU reports', tracker.wait_for_ecu(budget),
                 f'first SYSTEM_RPT: {tracker.transitions[:1]}'):
        return {'checks': checks}
    engaged = tracker.engage(budget)
    states = [state for _, state, _ in tracker.transitions]
    seen = [s for i, s in enumerate(states) if i == 0 or states[i - 1] != s]
    check('engage', engaged and seen[-3:] == ['MANUAL', 'READY', 'ACTIVE'],
          f'ECU states seen {seen}')
    if not engaged:
        return {'checks': checks}
    s0, v0 = tracker.state.s, tracker.state.v
    tracker.run_ticks(drive_s, throttle=30.0)
    s1, v1 = tracker.state.s, tracker.state.v
    still_active = tracker.ecu_is(EcuState.ACTIVE) and tracker.handshake.phase is Phase.ACTIVE
    check('drive', still_active and s1 - s0 > 1.0 and v1 > v0 + 0.2,
          f'{drive_s:.1f} s at 30 % pedal: s {s0:.2f} -> {s1:.2f} m, '
          f'v {v0:.2f} -> {v1:.2f} m/s, pedal_output {tracker.ecu_output()}')
    tracker.handshake.shutdown()  # neutral pedals with ENABLE=0 and SYSTEM_CMD DISABLE
    done = tracker.run_ticks(budget, until=lambda: tracker.ecu_is(EcuState.READY,
                                                                  Reason.DISABLE_CMD))
    check('disengage', done, f'ECU {tracker.ecu.state.name}/{tracker.ecu.reason.name} after '
          f'SYSTEM_CMD DISABLE')

    # 2. a bad-CRC THROTTLE_CMD while ACTIVE
    bad_before = tracker.ecu_count('rx_bad_crc')
    engaged = tracker.engage(budget)
    check('re-engage for the bad-CRC frame', engaged)
    if engaged:
        tracker.run_ticks(0.3, throttle=10.0)
        frame = next(m for m in tracker.frames.frames(CommandIntent(10.0, 0.0, True))
                     if tracker.codec.frame_name(m.arbitration_id) == 'THROTTLE_CMD')
        data = bytearray(frame.data)
        data[7] ^= 0x5A  # the CRC byte (CRC: 56|8 in eco_dbw.dbc); the counter stays unused
        bad = can.Message(arbitration_id=frame.arbitration_id, data=bytes(data),
                          is_extended_id=False)
        tracker.bus.send(bad, timeout=1.0)
        tracker.sent += 1
        rejected = tracker.run_ticks(budget, until=lambda: tracker.ecu_is(
            EcuState.READY, Reason.BAD_CRC) and tracker.ecu_count('rx_bad_crc') > bad_before)
        check('bad CRC rejected', rejected and tracker.handshake.phase is Phase.DISENGAGED
              and tracker.ecu_count('rx_bad_crc') == bad_before + 1,
              f'ECU {tracker.ecu.state.name}/{tracker.ecu.reason.name}, rx_bad_crc '
              f'{bad_before} -> {tracker.ecu_count("rx_bad_crc")}, tracker '
              f'{tracker.handshake.phase.value}: {tracker.handshake.detail}')
        tracker.run_ticks(0.2)  # the disengaged handshake's DISABLE and neutral frames

    # 3. the watchdog: commands stop while ACTIVE
    timeout_s = COMMAND_TIMEOUT_S * scale
    timeouts_before = tracker.ecu_count('timeouts')
    engaged = tracker.engage(budget)
    check('re-engage for the watchdog', engaged)
    if engaged:
        tracker.run_ticks(0.3, throttle=10.0)
        silent_from = tracker.last_command_t
        end = tracker.now() + timeout_s * 5 + 2.0
        while tracker.now() < end and not tracker.ecu_is(EcuState.READY, Reason.TIMEOUT):
            tracker.pump(tracker.now() + 0.01)
        tripped = tracker.ecu_is(EcuState.READY, Reason.TIMEOUT)
        after = tracker.ecu_t - silent_from
        # SYSTEM_RPT comes every 100 ms: the trip is seen up to one period (scaled) late
        check('watchdog trip', tripped and after >= timeout_s
              and tracker.ecu_count('timeouts') == timeouts_before + 1,
              f'commands stopped; TIMEOUT reported {after * 1000:.0f} ms later '
              f'(ECU command timeout {timeout_s * 1000:.0f} ms = 100 ms x {scale:.1f}), '
              f'timeouts {timeouts_before} -> {tracker.ecu_count("timeouts")}')
    tracker.handshake.shutdown()
    tracker.run_ticks(0.2)
    return {'checks': checks, 'watchdog_timeout_s': timeout_s}


def run_tracker(transport: CanTransport, scale: float, drive_s: float, done, conn) -> None:
    try:
        bus = open_bus(transport)
        rcvbuf = size_receive_buffer(bus)
        tracker = Tracker(bus, scale)
        try:
            result = scenario(tracker, drive_s)
        finally:
            done.set()
        result.update(
            report_gaps=tracker.report_gaps,
            frames_sent=tracker.sent, frames_received=tracker.received,
            send_errors=tracker.send_errors, transitions=tracker.transitions,
            bridge_counts=asdict(tracker.bridge.counts), kernel_drops=kernel_drops(bus),
            rcvbuf=rcvbuf)
        bus.shutdown()
    except Exception as err:  # noqa: BLE001 - reported to the parent, which fails
        result = {'error': f'{type(err).__name__}: {err}'}
    conn.send(result)
    conn.close()


# --------------------------------------------------------------------------- throughput

def run_sink(transport: CanTransport, frames: int, idle_s: float, rcvbuf_bytes: int, ready,
             conn) -> None:
    try:
        bus = open_bus(transport)
        rcvbuf = size_receive_buffer(bus, rcvbuf_bytes) if rcvbuf_bytes else \
            receive_buffer(bus)
        seen = bytearray(frames)
        received = duplicates = out_of_order = foreign = 0
        last = -1
        first_t = last_t = None
        ready.set()
        while True:
            msg = bus.recv(timeout=idle_s)
            if msg is None:
                break
            if msg.arbitration_id != THROUGHPUT_ID or len(msg.data) < 4:
                foreign += 1
                continue
            seq = int.from_bytes(msg.data[:4], 'little')
            now = time.monotonic()
            first_t = now if first_t is None else first_t
            last_t = now
            received += 1
            if seq >= frames or seen[seq]:
                duplicates += 1
            else:
                seen[seq] = 1
            if seq < last:
                out_of_order += 1
            last = seq
            if seq == frames - 1 and received >= frames:
                break
        result = {'expected': frames, 'received': received,
                  'missing': frames - sum(seen), 'duplicates': duplicates,
                  'out_of_order': out_of_order, 'foreign': foreign,
                  'kernel_drops': kernel_drops(bus), 'rcvbuf': rcvbuf,
                  'receive_s': (last_t - first_t) if first_t is not None else 0.0}
        bus.shutdown()
    except Exception as err:  # noqa: BLE001 - reported to the parent, which fails
        result = {'error': f'{type(err).__name__}: {err}'}
    conn.send(result)
    conn.close()


def run_source(transport: CanTransport, frames: int, rate: float, conn) -> None:
    """Send `frames` numbered frames, paced to at most `rate` frames/s (0: unpaced)."""
    try:
        bus = open_bus(transport)
        errors = 0
        start = time.monotonic()
        for seq in range(frames):
            if rate > 0 and seq % 20 == 0:
                ahead = start + seq / rate - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)
            msg = can.Message(arbitration_id=THROUGHPUT_ID, is_extended_id=False,
                              data=seq.to_bytes(4, 'little') + b'\xec\x0b\xa5\x5a')
            while True:
                try:
                    bus.send(msg, timeout=1.0)
                    break
                except can.CanError:
                    errors += 1  # a full transmit queue: counted, and sent again
                    if errors > 1000:
                        raise
                    time.sleep(0.001)
        elapsed = time.monotonic() - start
        result = {'sent': frames, 'send_retries': errors, 'send_s': elapsed}
        bus.shutdown()
    except Exception as err:  # noqa: BLE001 - reported to the parent, which fails
        result = {'error': f'{type(err).__name__}: {err}'}
    conn.send(result)
    conn.close()


# --------------------------------------------------------------------------- parent

def _start(ctx, target, args):
    parent_end, child_end = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=target, args=(*args, child_end), daemon=True)
    proc.start()
    child_end.close()
    return proc, parent_end


def _result(proc, conn, timeout_s: float, name: str) -> dict:
    got = conn.recv() if conn.poll(timeout_s) else {'error': f'{name}: no result in '
                                                    f'{timeout_s:.0f} s'}
    proc.join(5.0)
    if proc.is_alive():
        proc.kill()
        proc.join()
    return got


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--interface', default='', help='socketcan, udp_multicast (default: '
                        'ECO_CAN_INTERFACE, else the machine default)')
    parser.add_argument('--channel', default='')
    parser.add_argument('--calibration', help='JSON of the host workload (--calibrate)')
    parser.add_argument('--calibrate', metavar='FILE', help='write this machine\'s workload '
                        'time to FILE and exit')
    parser.add_argument('--frames', type=int, default=20000, help='throughput frames')
    parser.add_argument('--rate', type=float, default=4000.0,
                        help='throughput pacing, frames/s (0: unpaced)')
    parser.add_argument('--sink-rcvbuf', type=int, default=RCVBUF_BYTES,
                        help='SO_RCVBUF of the throughput sink, bytes (0: the kernel default; '
                        'to show that losses are caught)')
    parser.add_argument('--drive-s', type=float, default=3.0)
    parser.add_argument('--scale', type=float, help='override the measured slowdown factor')
    ns = parser.parse_args(argv)
    if ns.calibrate:
        seconds = calibration_workload()
        Path(ns.calibrate).write_text(json.dumps({'workload_s': seconds}) + '\n')
        log(f'calibration workload {seconds * 1000:.1f} ms -> {ns.calibrate}')
        return 0

    started = time.monotonic()
    transport = resolve_transport(ns.interface, ns.channel)
    factor, here, host = slowdown_factor(ns.calibration)
    scale = ns.scale if ns.scale else factor
    log(f'main() at monotonic {started:.1f} s (the guest\'s uptime: imports done)')
    log(f'transport {transport.describe()}; workload {here * 1000:.1f} ms here'
        + (f', {host * 1000:.1f} ms on the host: slowdown {factor:.1f}' if host else '')
        + f'; timeouts scaled x{scale:.1f}; rmem_max {rmem_max()}')
    phases = {'calibration': round(time.monotonic() - started, 1)}
    dbw_start = time.monotonic()
    iface_before = interface_drops(transport)
    ctx = multiprocessing.get_context('fork')  # the imports are done once, here
    summary: dict = {'transport': transport.describe(), 'slowdown': round(factor, 2),
                     'scale': round(scale, 2), 'workload_ms': round(here * 1000, 2),
                     'host_workload_ms': round(host * 1000, 2) if host else None,
                     'rmem_max': rmem_max()}
    failures: list[str] = []

    # the DBW scenarios: ECU and tracker processes
    ready, stop, done = ctx.Event(), ctx.Event(), ctx.Event()
    ecu_proc, ecu_conn = _start(ctx, run_ecu, (transport, scale, ready, stop, done))
    if not ready.wait(30.0 * scale):
        failures.append('the ECU process did not start')
    trk_proc, trk_conn = _start(ctx, run_tracker, (transport, scale, ns.drive_s, done))
    tracker = _result(trk_proc, trk_conn, 120.0 + 30.0 * scale, 'tracker')
    stop.set()
    ecu = _result(ecu_proc, ecu_conn, 30.0 + 10.0 * scale, 'ECU')
    summary['tracker'], summary['ecu'] = tracker, ecu
    for name, part in (('tracker', tracker), ('ECU', ecu)):
        if 'error' in part:
            failures.append(f'{name}: {part["error"]}')
    failures += [f'{c["name"]}: {c["detail"]}' for c in tracker.get('checks', [])
                 if not c['pass']]
    if 'checks' in tracker and len(tracker['checks']) < 7:
        failures.append(f'only {len(tracker["checks"])} of 7 scenario checks ran')
    if 'counts' in ecu:
        c = ecu['counts']
        # exactly the injected faults: one bad CRC, one timeout, no lost command frame
        for key, want in (('rx_bad_crc', 1), ('timeouts', 1), ('rx_bad_counter', 0),
                          ('rx_invalid', 0), ('rx_conflicts', 0)):
            if c[key] != want:
                failures.append(f'ECU {key} = {c[key]}, expected {want}')
        if ecu['send_errors'] or ecu['receive_errors']:
            failures.append(f'ECU send/receive errors {ecu["send_errors"]}/'
                            f'{ecu["receive_errors"]}')
    if 'counts' in ecu and 'frames_sent' in tracker \
            and ecu['counts']['rx_frames'] != tracker['frames_sent']:
        # every command frame the tracker sent (the bad-CRC one too) reached the ECU
        failures.append(f'command frames lost: the tracker sent {tracker["frames_sent"]}, '
                        f'the ECU received {ecu["counts"]["rx_frames"]}')
    if 'bridge_counts' in tracker:
        b = tracker['bridge_counts']
        if b['bad_crc'] or b['invalid']:
            failures.append(f'corrupt reports rejected by the bridge decoding: {b}')
        # A report missing by counter must be one the ECU dropped itself and counted (a
        # physics step later than a report period after a stall of the slow guest sends
        # only the newest value of an ID): any more were lost between the processes.
        dropped = ecu.get('reports_dropped_at_tracker_end')
        if dropped is None or tracker['report_gaps'] > dropped:
            failures.append(f'report frames lost in transit: {tracker["report_gaps"]} missing '
                            f'by counter at the tracker, {dropped} dropped and counted by the '
                            f'ECU')
        if tracker['send_errors']:
            failures.append(f'tracker send errors {tracker["send_errors"]}')

    phases['dbw'] = round(time.monotonic() - dbw_start, 1)
    # throughput: numbered frames from a source to a sink process
    throughput_start = time.monotonic()
    if ns.frames > 0:
        ready = ctx.Event()
        sink_proc, sink_conn = _start(ctx, run_sink,
                                        (transport, ns.frames, 2.0 + 1.0 * scale,
                                         ns.sink_rcvbuf, ready))
        if not ready.wait(30.0 * scale):
            failures.append('the sink process did not start')
        src_proc, src_conn = _start(ctx, run_source, (transport, ns.frames, ns.rate))
        budget = 60.0 + ns.frames / 200.0 * max(1.0, scale / 10.0)
        source = _result(src_proc, src_conn, budget, 'source')
        sink = _result(sink_proc, sink_conn, budget, 'sink')
        summary['throughput'] = {'source': source, 'sink': sink, 'rate_limit': ns.rate}
        for name, part in (('source', source), ('sink', sink)):
            if 'error' in part:
                failures.append(f'throughput {name}: {part["error"]}')
        if 'received' in sink:
            fps = sink['received'] / sink['receive_s'] if sink['receive_s'] > 0 else 0.0
            summary['throughput']['frames_per_s'] = round(fps)
            if sink['missing'] or sink['duplicates'] or sink['received'] != ns.frames:
                failures.append(f'throughput: {sink["received"]} of {ns.frames} received, '
                                f'{sink["missing"]} missing, {sink["duplicates"]} duplicated')

    phases['throughput'] = round(time.monotonic() - throughput_start, 1)
    summary['phases_s'] = phases
    # drops wherever the kernel reports them
    drops = {'ecu_socket': ecu.get('kernel_drops'), 'tracker_socket':
             tracker.get('kernel_drops'),
             'sink_socket': summary.get('throughput', {}).get('sink', {}).get('kernel_drops')}
    iface_after = interface_drops(transport)
    for key in ('rx_dropped', 'tx_dropped'):
        if key in iface_before and key in iface_after:
            drops[f'{transport.channel}_{key}'] = iface_after[key] - iface_before[key]
    summary['kernel_drops'] = drops
    for where, count in drops.items():
        if count:
            failures.append(f'kernel-reported drops at {where}: {count}')
    if transport.interface == 'socketcan' and None in (drops['ecu_socket'],
                                                        drops['tracker_socket']):
        failures.append('the kernel drop count (SO_MEMINFO) could not be read')
    frames_total = (tracker.get('frames_sent', 0) + tracker.get('frames_received')
                    + ecu.get('counts', {}).get('rx_frames')
                    + summary.get('throughput', {}).get('sink', {}).get('received', 0))
    summary['frames_total'] = frames_total
    summary['failures'] = failures
    summary['wall_s'] = round(time.monotonic() - started, 1)
    summary['verdict'] = 'FAIL' if failures else 'PASS'
    for failure in failures:
        log('FAIL', failure)
    print(f'{MARKER} {json.dumps(summary, sort_keys=True)}', flush=True)
    return 0 if not failures else 1


if __name__ == '__main__':
    sys.exit(main())
