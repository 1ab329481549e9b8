import math

import pytest
from dbw_can_bridge.codec import CounterCheck, Decoded, RejectReason
from dbw_can_bridge.ecu import EcuConfig, EcuCore
from dbw_can_bridge.profiles import load_profile
from dbw_can_bridge.protocol import DriveMode, EcuState, Reason, Request
from dbw_can_bridge.sim_harness import CODEC, PARAMS
from dbw_can_bridge.sim_harness import SimHarness as Harness
from dbw_can_bridge.vehicle_model import Disturbances


def test_starts_manual_and_follows_the_documented_handshake():
    h = Harness()
    assert h.ecu.state is EcuState.MANUAL
    h.advance(0.04, pedal=0.0, enable=False)
    assert h.ecu.state is EcuState.READY
    h.system(Request.ENABLE)
    assert h.ecu.state is EcuState.ACTIVE and h.ecu.reason is Reason.NONE


@pytest.mark.parametrize('setup, problem', [
    ('manual', 'needs READY'),
    ('pedal', 'not zero'),
    ('stale', 'no fresh'),
    ('override', 'override'),
])
def test_enable_is_refused_unless_ready_with_zero_pedal_fresh_commands_and_no_override(
        setup, problem):
    h = Harness()
    if setup != 'manual':
        h.advance(0.1, pedal=0.0, enable=False)
    if setup == 'pedal':
        h.commands(pedal=5.0, enable=False)
    elif setup == 'stale':
        h.advance(0.2)
    elif setup == 'override':
        h.send('DRIVER_OVERRIDE_TEST', {'OVERRIDE': 1})
    h.system(Request.ENABLE)
    assert h.ecu.state is not EcuState.ACTIVE
    assert h.ecu.reason is Reason.ENABLE_REJECTED and problem in h.ecu.last_enable_rejection
    assert h.ecu.counts.enable_rejections == 1


def test_command_watchdog_99_ms_keeps_active_101_ms_disengages():
    h = Harness()
    h.engage()
    h.commands(pedal=0.0)
    last = h.now
    h.ecu.step(last + 0.099)
    assert h.ecu.state is EcuState.ACTIVE
    h.ecu.step(last + 0.101)
    assert h.ecu.state is EcuState.READY
    assert h.ecu.reason is Reason.TIMEOUT and h.ecu.counts.timeouts == 1
    assert h.ecu.safe_stop


def test_one_fresh_and_one_stale_command_still_times_out():
    h = Harness()
    h.engage()
    for _ in range(10):
        h.send('THROTTLE_CMD', {'PEDAL_CMD': 0.0, 'ENABLE': 1})
        h.advance(0.02)
    assert h.ecu.state is EcuState.READY and h.ecu.reason is Reason.TIMEOUT


def _cruise_then(h, action, v_target=15.0):
    """Engage, accelerate to v_target, then apply `action` (stop commanding or disable)."""
    h.engage()
    while h.ecu.vehicle_state.v < v_target:
        h.advance(0.02, pedal=60.0)
    assert h.ecu.state is EcuState.ACTIVE
    action(h)
    start = len(h.trace)
    h.advance(15.0)
    return h.trace[start:]


@pytest.mark.parametrize('action, reason', [
    (lambda h: None, Reason.TIMEOUT),
    (lambda h: h.system(Request.DISABLE), Reason.DISABLE_CMD),
])
def test_disengage_while_moving_stops_the_car_within_the_configured_decel(action, reason):
    config = EcuConfig(safe_stop_decel=2.0)
    h = Harness(config)
    after = _cruise_then(h, action)
    assert h.ecu.state is EcuState.READY and h.ecu.reason is reason
    accels = [st.a for _, st in after]
    assert min(accels) >= -config.safe_stop_decel - 1e-6
    assert min(accels) < -0.9 * config.safe_stop_decel  # it really brakes, not coasts
    assert after[-1][1].v == 0.0
    stopped_at = next(t for t, st in after if st.v == 0.0) - after[0][0]
    # 15 m/s at <= 2 m/s^2 takes 7.5 s, plus throttle release and brake ramp-up
    assert 7.5 <= stopped_at <= 10.0
    assert all(st.v >= 0.0 for _, st in after)
    assert h.ecu.drive_mode is DriveMode.SAFE_STOP and h.ecu.brake_request > 0


def test_bad_crc_is_rejected_counted_and_disengages():
    h = Harness()
    h.engage()
    bad = h.frame('THROTTLE_CMD', {'PEDAL_CMD': 20.0, 'ENABLE': 1})
    bad.data[7] ^= 0x01
    result = h.ecu.on_frame(bad, h.now)
    assert result.reason is RejectReason.BAD_CRC
    assert h.ecu.counts.rx_bad_crc == 1
    assert h.ecu.state is EcuState.READY and h.ecu.reason is Reason.BAD_CRC
    assert h.ecu.throttle_request == 0.0  # the rejected pedal was never applied
    h.advance(0.02)
    rpt = h.decoded_reports('THROTTLE_RPT')[-1][1].signals
    assert rpt['BAD_CRC'] == 1 and rpt['PEDAL_CMD'] == 0.0


def test_a_skipped_counter_is_rejected_counted_and_disengages():
    h = Harness()
    h.engage()
    last = h.ecu._counter_check.last(0x1A0)
    result = h.send('THROTTLE_CMD', {'PEDAL_CMD': 10.0, 'ENABLE': 1}, counter=last + 2)
    assert result.reason is RejectReason.BAD_COUNTER and 'skipped' in result.detail
    assert h.ecu.counts.rx_bad_counter == 1
    assert h.ecu.state is EcuState.READY and h.ecu.reason is Reason.BAD_COUNTER


def test_a_repeated_counter_is_a_conflict_that_latches_fault_at_once():
    h = Harness()
    h.engage()
    last = h.ecu._counter_check.last(0x1A0)
    result = h.send('THROTTLE_CMD', {'PEDAL_CMD': 10.0, 'ENABLE': 1}, counter=last)
    assert result.reason is RejectReason.COUNTER_CONFLICT and 'repeated' in result.detail
    assert h.ecu.state is EcuState.FAULT and h.ecu.reason is Reason.COUNTER_CONFLICT
    assert h.ecu.counts.rx_conflicts == 1
    # a CLEAR within conflict_hold_s is refused: a second stream may still be on the bus
    h.system(clear=True)
    assert h.ecu.state is EcuState.FAULT and h.ecu.reason is Reason.CLEAR_REJECTED
    h.advance(1.0, pedal=0.0, enable=False)
    h.system(clear=True)
    assert h.ecu.state is EcuState.READY and h.ecu.reason is Reason.CLEARED


def test_fault_after_n_rejections_in_a_row_latches_until_clear_then_enable():
    h = Harness(EcuConfig(fault_after_rejections=3))
    h.engage()
    for _ in range(2):
        bad = h.frame('BRAKE_CMD', {'DECEL_CMD': 1.0, 'ENABLE': 1})
        bad.data[7] ^= 0x80
        h.ecu.on_frame(bad, h.now)
    assert h.ecu.state is EcuState.READY
    h.commands()  # a valid frame breaks the run
    assert h.ecu.counts.rejects_in_a_row == 0
    for _ in range(3):
        bad = h.frame('BRAKE_CMD', {'DECEL_CMD': 1.0, 'ENABLE': 1})
        bad.data[7] ^= 0x80
        h.ecu.on_frame(bad, h.now)
    assert h.ecu.state is EcuState.FAULT and h.ecu.reason is Reason.BAD_CRC
    # valid traffic and enables do not unlatch a fault
    h.advance(0.5, pedal=0.0, enable=False)
    h.system(Request.ENABLE)
    assert h.ecu.state is EcuState.FAULT
    # a clear with an enable in the same frame clears but does not enable
    h.system(Request.ENABLE, clear=True)
    assert h.ecu.state is EcuState.READY and h.ecu.reason is Reason.CLEARED
    h.advance(0.04, pedal=0.0, enable=False)
    h.system(Request.ENABLE)
    assert h.ecu.state is EcuState.ACTIVE


def test_throttle_with_brake_gives_brake_and_flags_the_conflict():
    h = Harness()
    h.engage()
    h.advance(2.0, pedal=50.0)
    v_before = h.ecu.vehicle_state.v
    h.advance(2.0, pedal=50.0, decel=1.5)
    assert h.ecu.state is EcuState.ACTIVE
    assert h.ecu.conflict and h.ecu.counts.conflicts == 1
    assert h.ecu.reason is Reason.CONFLICT
    assert h.ecu.throttle_request == 0.0 and h.ecu.brake_request == 1.5
    assert h.ecu.vehicle_state.v < v_before
    assert h.ecu.vehicle_state.a == pytest.approx(
        -1.5 - PARAMS_RESIST(h) / h.ecu.vehicle.params.effective_mass, abs=0.05)
    rpt = h.decoded_reports('BRAKE_RPT')[-1][1].signals
    assert rpt['CONFLICT'] == 1 and rpt['CONFLICTS'] == 1
    h.advance(0.5, pedal=0.0, decel=1.5)
    assert not h.ecu.conflict


def PARAMS_RESIST(h):
    st = h.ecu.vehicle_state
    return h.ecu.vehicle.params.resistance_force(st.v, st.s)


def test_driver_override_frame_latches_until_released_and_cleared():
    h = Harness()
    h.engage()
    h.advance(3.0, pedal=40.0)
    v_override = h.ecu.vehicle_state.v
    h.send('DRIVER_OVERRIDE_TEST', {'OVERRIDE': 1})
    assert h.ecu.state is EcuState.MANUAL and h.ecu.reason is Reason.OVERRIDE
    assert h.ecu.override_latched and not h.ecu.safe_stop
    h.advance(3.0)
    assert h.ecu.vehicle_state.v == pytest.approx(v_override, abs=0.3)  # the driver holds it
    h.commands(enable=False, clear=True)  # still pressed: stays latched
    assert h.ecu.override_latched and h.ecu.state is EcuState.MANUAL
    h.send('DRIVER_OVERRIDE_TEST', {'OVERRIDE': 0})
    assert h.ecu.override_latched  # releasing alone does not unlatch
    h.advance(0.04, pedal=0.0, enable=False)
    assert h.ecu.state is EcuState.MANUAL
    h.system(clear=True)
    assert not h.ecu.override_latched and h.ecu.state is EcuState.READY
    h.advance(0.04, pedal=0.0, enable=False)
    h.system(Request.ENABLE)
    assert h.ecu.state is EcuState.ACTIVE


def test_override_parameter_fires_at_the_configured_time():
    h = Harness(EcuConfig(override_at_s=1.0))
    h.engage()
    h.advance(0.5, pedal=10.0)
    assert h.ecu.state is EcuState.ACTIVE
    h.advance(0.6, pedal=10.0)
    assert h.ecu.state is EcuState.MANUAL and h.ecu.override_latched


def test_vehicle_is_held_at_its_start_point_until_first_active():
    h = Harness()
    h.advance(2.0, pedal=0.0, enable=False)
    assert h.ecu.state is EcuState.READY
    odo = h.decoded_reports('ODOMETRY')
    speeds = [d.signals['SPEED'] for _, d in h.decoded_reports('VEHICLE_STATE')]
    assert {d.signals['DISTANCE'] for _, d in odo} == {-10.0}
    assert set(speeds) == {5.0}
    h.system(Request.ENABLE)
    h.advance(1.0, pedal=0.0)
    assert h.decoded_reports('ODOMETRY')[-1][1].signals['DISTANCE'] > -9.0


def test_reports_come_at_the_architecture_periods_with_counters_and_crcs():
    h = Harness()
    h.advance(1.0)
    counts = {}
    check = CounterCheck()
    for _, msg in h.reports:
        got = CODEC.decode(msg, check)
        assert isinstance(got, Decoded), got
        counts[got.name] = counts.get(got.name, 0) + 1
    assert counts == {'VEHICLE_STATE': 100, 'THROTTLE_RPT': 50, 'BRAKE_RPT': 50,
                      'ODOMETRY': 50, 'SYSTEM_RPT': 10}
    counters = [d.counter for _, d in h.decoded_reports('VEHICLE_STATE')]
    assert counters[:18] == list(range(16)) + [0, 1]


def test_system_report_carries_state_reason_and_counts():
    h = Harness()
    h.engage()
    bad = h.frame('THROTTLE_CMD', {})
    bad.data[7] ^= 0x10
    h.ecu.on_frame(bad, h.now)
    h.advance(0.1)
    rpt = h.decoded_reports('SYSTEM_RPT')[-1][1].signals
    assert rpt['STATE'] == EcuState.READY and rpt['REASON'] == Reason.BAD_CRC
    assert rpt['RX_BAD_CRC'] == 1 and rpt['SAFE_STOP'] == 1


def test_sensor_noise_drop_and_jitter_are_seeded_and_bounded():
    noisy = Disturbances(speed_noise_std=0.1, speed_bias=0.5, report_drop_prob=0.2,
                         report_jitter_s=0.004, seed=7)
    runs = []
    for _ in range(2):
        h = Harness(disturbances=noisy)
        h.advance(2.0)
        runs.append([(t, bytes(m.data), m.timestamp) for t, m in h.reports])
    assert runs[0] == runs[1]  # same seed, same frames
    h = Harness(disturbances=noisy)
    h.advance(2.0)
    speeds = [d.signals['SPEED'] for _, d in _decode_all(h, 'VEHICLE_STATE')]
    assert 150 < len(speeds) < 180  # ~20 % of 200 dropped
    assert sum(speeds) / len(speeds) == pytest.approx(5.5, abs=0.05)
    delays = []
    for t, msg in h.reports:
        tick = math.floor(msg.timestamp * 100 + 1e-6) / 100  # reports are made on the 10 ms ticks
        delays.append(msg.timestamp - tick)
        assert msg.timestamp <= t + 1e-9  # never released before its (delayed) time
    assert 0.0 <= min(delays) and max(delays) <= 0.004 + 1e-9
    assert max(delays) > 0.003  # the jitter is really applied
    other = Harness(disturbances=Disturbances(speed_noise_std=0.1, seed=8))
    other.advance(0.1)
    assert [bytes(m.data) for _, m in other.reports] != [bytes(m.data) for _, m in
                                                         h.reports[:len(other.reports)]]


def _decode_all(h, name):
    return [(t, CODEC.decode(m)) for t, m in h.reports if CODEC.frame_name(m.arbitration_id) == name]


def test_frames_on_other_ids_are_ignored():
    h = Harness()
    h.advance(0.1, pedal=0.0, enable=False)
    report = CODEC.encode('VEHICLE_STATE', {'SPEED': 30.0}, 0)
    assert h.ecu.on_frame(report, h.now) is None
    assert h.ecu.counts.rx_ignored == 1 and h.ecu.state is EcuState.READY


def test_after_a_stall_only_the_newest_report_of_each_id_goes_out():
    h = Harness()
    h.advance(0.1)
    dropped = h.ecu.counts.reports_dropped
    burst = h.ecu.step(h.now + 0.04)  # the host stalled for 40 ms
    ids = [m.arbitration_id for m in burst]
    assert len(ids) == len(set(ids))
    assert 0x1B2 in ids and h.ecu.counts.reports_dropped > dropped
    odometry = next(m for m in burst if m.arbitration_id == 0x1B3)
    assert odometry.timestamp == pytest.approx(h.now + 0.04)


def test_the_core_emulates_the_profile_it_is_given_and_loads_none_itself():
    # loading a default inside EcuCore had closed ecu -> profiles -> pacmod3 -> ecu
    with pytest.raises(TypeError, match='profile'):
        EcuCore(PARAMS)
    with pytest.raises(TypeError, match='DbwProfile'):
        EcuCore(PARAMS, profile='pacmod3')
    pacmod3 = load_profile('pacmod3')
    ecu = EcuCore(PARAMS, profile=pacmod3)
    assert ecu.profile is pacmod3 and ecu.codec.dbc_path == pacmod3.dbc_path()


def test_unknown_config_keys_are_refused_with_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown ECU keys \['bogus'\]; known: .*'s0'"):
        EcuConfig.from_mapping({'bogus': 1, 's0': 0.0})
    assert EcuConfig.from_mapping(None) == EcuConfig()
