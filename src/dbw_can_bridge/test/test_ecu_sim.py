"""The ECU process wrapper on a real python-can bus (virtual, in-process) and its settings."""
import threading
import time

import can
import pytest
from dbw_can_bridge.codec import CounterCheck, DbwCodec, Decoded, RejectReason
from dbw_can_bridge.ecu_sim import EcuSimProcess, load_settings, main, parse_args
from dbw_can_bridge.protocol import EcuState, Reason
from dbw_can_bridge.transport import CanTransport, open_bus


def test_settings_come_from_yaml_with_command_line_overrides():
    settings = load_settings(parse_args(['--seed', '42', '--extra-delay', '0.1', '--no-hold',
                                         '--report-drop', '0.05', '--override-at', '3']))
    assert settings.vehicle == 'default'
    assert settings.disturbances.seed == 42 and settings.disturbances.extra_delay_s == 0.1
    assert settings.disturbances.report_drop_prob == 0.05
    assert settings.ecu.hold_until_active is False and settings.ecu.override_at_s == 3.0
    assert settings.ecu.command_timeout_s == 0.1 and settings.ecu.fault_after_rejections == 3


def test_bad_configuration_exits_2_with_the_reason(tmp_path, capsys):
    bad = tmp_path / 'ecu.yaml'
    bad.write_text('ecu:\n  command_timeout: 0.1\n')
    assert main(['--config', str(bad), '--interface', 'virtual']) == 2
    assert 'unknown ECU keys' in capsys.readouterr().err
    assert main(['--interface', 'virtual', '--gain-error', '-2']) == 2
    assert main(['--interface', 'pcan']) == 2


def test_main_runs_for_a_duration_and_exits_0(capsys):
    assert main(['--interface', 'virtual', '--channel', 'eco_sim_main', '--duration', '0.3']) == 0
    assert 'state=MANUAL' in capsys.readouterr().out


@pytest.fixture
def running_sim():
    channel = f'eco_sim_test_{time.monotonic_ns()}'
    transport = CanTransport('virtual', channel)
    sim_bus = open_bus(transport)
    settings = load_settings(parse_args([]))
    sim = EcuSimProcess(settings, sim_bus)
    thread = threading.Thread(target=sim.run, daemon=True)
    thread.start()
    tracker = open_bus(transport)
    try:
        yield sim, tracker
    finally:
        sim.running = False
        thread.join(2.0)
        tracker.shutdown()
        sim_bus.shutdown()


def _pedal_stream(bus, codec):
    """Counters, a mutable pedal demand, and a sender of one THROTTLE_CMD + BRAKE_CMD pair."""
    counters = {name: codec.new_counter(name) for name in ('THROTTLE_CMD', 'BRAKE_CMD', 'SYSTEM_CMD')}
    demand = {'pedal': 0.0, 'enable': False}

    def send_commands():
        bus.send(codec.encode('THROTTLE_CMD', {'PEDAL_CMD': demand['pedal'],
                                               'ENABLE': demand['enable']},
                              counters['THROTTLE_CMD'].next()))
        bus.send(codec.encode('BRAKE_CMD', {'ENABLE': demand['enable']},
                              counters['BRAKE_CMD'].next()))
    return counters, demand, send_commands


def _collect(bus, seconds, codec, on_tick=None):
    frames = []
    end = time.monotonic() + seconds
    next_cmd = time.monotonic()
    while time.monotonic() < end:
        if on_tick and time.monotonic() >= next_cmd:
            on_tick()
            next_cmd += 0.02
        msg = bus.recv(timeout=0.005)
        if msg is not None:
            frames.append((time.monotonic(), msg))
    return frames


def test_the_process_reports_on_time_and_runs_the_handshake_on_a_real_bus(running_sim):
    sim, tracker = running_sim
    codec = DbwCodec()
    counters, demand, send_commands = _pedal_stream(tracker, codec)

    frames = _collect(tracker, 1.0, codec, send_commands)
    assert sim.core.state is EcuState.READY
    check = CounterCheck()
    decoded = [codec.decode(m, check) for _, m in frames]
    # real counters and CRCs; a counter skips only where the ECU dropped a report that a
    # stalled (loaded) host made stale, and it counts those
    rejected = [d for d in decoded if not isinstance(d, Decoded)]
    assert all(r.reason is RejectReason.BAD_COUNTER for r in rejected), rejected[:3]
    assert len(rejected) <= sim.core.counts.reports_dropped
    decoded = [codec.decode(m) for _, m in frames]
    states = [(t, d) for (t, _), d in zip(frames, decoded, strict=True)
              if d.name == 'VEHICLE_STATE']
    # the 10 ms period is held by absolute deadlines: the mean does not drift (a loop that
    # sleeps 10 ms after its work would not stay near 10 ms; the bound leaves room for a
    # host so loaded that some reports are skipped)
    mean_period = (states[-1][0] - states[0][0]) / (len(states) - 1)
    assert 0.0095 <= mean_period <= 0.0125
    assert len(states) >= 85
    tracker.send(codec.encode('SYSTEM_CMD', {'REQUEST': 1}, counters['SYSTEM_CMD'].next()))
    demand.update(pedal=40.0, enable=True)
    _collect(tracker, 1.0, codec, send_commands)
    assert sim.core.state is EcuState.ACTIVE
    assert sim.core.vehicle_state.s > -10.0 + 4.0
    # silence: the watchdog disengages within the 100 ms timeout (+ one tick, + slack)
    silence = time.monotonic()
    while sim.core.state is EcuState.ACTIVE and time.monotonic() - silence < 1.0:
        time.sleep(0.005)
    assert sim.core.state is EcuState.READY and sim.core.reason is Reason.TIMEOUT
    assert time.monotonic() - silence < 0.5


def test_frames_arriving_between_ticks_are_handled_on_arrival(running_sim):
    sim, tracker = running_sim
    codec = DbwCodec()
    bad = codec.encode('THROTTLE_CMD', {}, 0)
    bad.data[7] ^= 0xFF
    tracker.send(bad)
    deadline = time.monotonic() + 1.0
    while sim.core.counts.rx_bad_crc == 0 and time.monotonic() < deadline:
        time.sleep(0.001)
    assert sim.core.counts.rx_bad_crc == 1
    tracker.send(can.Message(arbitration_id=0x1A0, data=b'\x00', is_extended_id=False))
    deadline = time.monotonic() + 1.0
    while sim.core.counts.rx_invalid == 0 and time.monotonic() < deadline:
        time.sleep(0.001)
    assert sim.core.counts.rx_invalid == 1


class _StallingClock:
    """time.monotonic that blocks once, as a descheduled process does, when armed."""

    def __init__(self):
        self.stall_s = 0.0

    def __call__(self) -> float:
        if self.stall_s:
            stall, self.stall_s = self.stall_s, 0.0
            time.sleep(stall)
        return time.monotonic()


def test_commands_queued_while_the_simulator_stalled_do_not_time_it_out():
    channel = f'eco_sim_stall_{time.monotonic_ns()}'
    transport = CanTransport('virtual', channel)
    sim_bus, tracker = open_bus(transport), open_bus(transport)
    clock = _StallingClock()
    sim = EcuSimProcess(load_settings(parse_args([])), sim_bus, clock=clock)
    thread = threading.Thread(target=sim.run, daemon=True)
    thread.start()
    codec = DbwCodec()
    counters, demand, send_commands = _pedal_stream(tracker, codec)
    try:
        _collect(tracker, 0.5, codec, send_commands)
        tracker.send(codec.encode('SYSTEM_CMD', {'REQUEST': 1}, counters['SYSTEM_CMD'].next()))
        demand.update(enable=True)
        _collect(tracker, 0.5, codec, send_commands)
        demand.update(pedal=10.0)
        assert sim.core.state is EcuState.ACTIVE
        timeouts_before = sim.core.counts.timeouts
        clock.stall_s = 0.3       # three command timeouts long; commands keep coming
        _collect(tracker, 0.8, codec, send_commands)
        assert sim.core.counts.timeouts == timeouts_before
        assert sim.core.state is EcuState.ACTIVE, sim.core.reason
    finally:
        sim.running = False
        thread.join(2.0)
        tracker.shutdown()
        sim_bus.shutdown()
