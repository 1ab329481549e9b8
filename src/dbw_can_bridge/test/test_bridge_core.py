import pytest
from dbw_can_bridge.bridge_core import LEVEL_ERROR, LEVEL_OK, LEVEL_WARN, BridgeCore
from dbw_can_bridge.codec import DbwCodec
from dbw_can_bridge.protocol import SPEED_INVALID, EcuState, Reason

CODEC = DbwCodec()


class Feed:
    def __init__(self, core):
        self.core = core
        self.counters = {}

    def send(self, name, signals, now, counter=None):
        if counter is None:
            counter = self.counters.get(name, -1) + 1
        self.counters[name] = counter % 16
        return self.core.on_frame(CODEC.encode(name, signals, counter % 16), now)


def test_odometry_extrapolates_the_last_distance_by_speed():
    core = BridgeCore(CODEC, distance_offset_m=100.0)
    feed = Feed(core)
    assert feed.send('VEHICLE_STATE', {'SPEED': 10.0}, 0.0) is None  # no position yet
    feed.send('ODOMETRY', {'DISTANCE': 5.0}, 1.000)
    sample = feed.send('VEHICLE_STATE', {'SPEED': 10.0, 'ACCEL': 0.5}, 1.012)
    assert sample.t == 1.012 and sample.v == 10.0 and sample.a == 0.5
    assert sample.s == pytest.approx(100.0 + 5.0 + 10.0 * 0.012)


def test_bus_receive_timestamps_give_the_stamp_and_the_extrapolation_interval():
    core = BridgeCore(CODEC)
    odo = CODEC.encode('ODOMETRY', {'DISTANCE': 5.0}, 0, timestamp=1000.000)
    vs = CODEC.encode('VEHICLE_STATE', {'SPEED': 10.0}, 0, timestamp=1000.010)
    core.on_frame(odo, 1000.0005)
    # the bridge thread was late for this frame: node-clock gap 2.5 ms, bus gap 10 ms
    sample = core.on_frame(vs, 1000.003)
    assert sample.t == 1000.010
    assert sample.s == pytest.approx(5.0 + 10.0 * 0.010)


def test_bus_timestamps_on_another_clock_are_not_used():
    core = BridgeCore(CODEC)  # e.g. use_sim_time: ROS time far from the kernel clock
    core.on_frame(CODEC.encode('ODOMETRY', {'DISTANCE': 5.0}, 0, timestamp=1.7e9), 50.0)
    sample = core.on_frame(CODEC.encode('VEHICLE_STATE', {'SPEED': 10.0}, 0,
                                        timestamp=1.7e9 + 0.01), 50.004)
    assert sample.t == 50.004 and sample.s == pytest.approx(5.0 + 10.0 * 0.004)


def test_a_held_vehicle_is_not_extrapolated():
    core = BridgeCore(CODEC)
    feed = Feed(core)
    feed.send('ODOMETRY', {'DISTANCE': -10.0, 'HELD': 1}, 1.0)
    assert feed.send('VEHICLE_STATE', {'SPEED': 5.0}, 1.015).s == -10.0


def test_invalid_speed_publishes_nothing_and_is_counted():
    core = BridgeCore(CODEC)
    feed = Feed(core)
    feed.send('ODOMETRY', {'DISTANCE': 0.0}, 1.0)
    assert feed.send('VEHICLE_STATE', {'SPEED': SPEED_INVALID}, 1.01) is None
    assert core.counts.speed_invalid == 1


def test_rejected_reports_are_counted_and_a_lost_counter_does_not_drop_good_data():
    core = BridgeCore(CODEC)
    feed = Feed(core)
    feed.send('ODOMETRY', {'DISTANCE': 0.0}, 1.0)
    feed.send('VEHICLE_STATE', {'SPEED': 1.0}, 1.01, counter=0)
    sample = feed.send('VEHICLE_STATE', {'SPEED': 2.0}, 1.02, counter=5)  # frames lost
    assert core.counts.bad_counter == 1 and sample is not None and sample.v == 2.0
    bad = CODEC.encode('VEHICLE_STATE', {'SPEED': 3.0}, 6)
    bad.data[7] ^= 1
    assert core.on_frame(bad, 1.03) is None and core.counts.bad_crc == 1


def _system(feed, now, state, reason=Reason.NONE, **extra):
    feed.send('SYSTEM_RPT', {'STATE': int(state), 'REASON': int(reason), **extra}, now)


def test_status_is_ok_with_fresh_reports_and_carries_the_required_keys():
    core = BridgeCore(CODEC)
    feed = Feed(core)
    feed.send('ODOMETRY', {'DISTANCE': 0.0}, 1.0)
    feed.send('VEHICLE_STATE', {'SPEED': 1.0}, 1.0)
    _system(feed, 1.0, EcuState.ACTIVE, RX_BAD_CRC=2, RX_BAD_COUNTER=1, TIMEOUTS=3)
    status = core.status(1.02)
    assert status.level == LEVEL_OK and status.message == 'ACTIVE'
    v = status.values
    assert (v['state'], v['reason'], v['enabled']) == ('ACTIVE', 'NONE', 'true')
    assert (v['rx_bad_crc'], v['rx_bad_counter'], v['timeouts']) == ('2', '1', '3')
    assert float(v['report_age_ms']) == pytest.approx(20.0)


def test_report_timeout_is_an_error_and_counted_once_per_outage():
    core = BridgeCore(CODEC, vehicle_state_timeout_s=0.05)
    feed = Feed(core)
    nothing = core.status(0.0)
    assert nothing.level == LEVEL_ERROR  # nothing received yet
    assert nothing.values['state'] == ''  # '' means the ECU has not reported
    feed.send('VEHICLE_STATE', {'SPEED': 1.0}, 1.0)
    _system(feed, 1.0, EcuState.READY)
    assert core.status(1.04).level == LEVEL_OK
    stale = core.status(1.06)
    assert stale.level == LEVEL_ERROR and 'VEHICLE_STATE timeout' in stale.message
    core.status(1.2)
    assert core.counts.report_timeouts == 2  # the start-up outage and this one
    feed.send('VEHICLE_STATE', {'SPEED': 1.0}, 1.3)
    _system(feed, 1.3, EcuState.READY)
    assert core.status(1.31).level == LEVEL_OK


def test_fault_is_an_error_and_override_a_warning():
    core = BridgeCore(CODEC)
    feed = Feed(core)
    feed.send('VEHICLE_STATE', {'SPEED': 1.0}, 1.0)
    _system(feed, 1.0, EcuState.FAULT, Reason.BAD_COUNTER)
    status = core.status(1.01)
    assert status.level == LEVEL_ERROR and 'FAULT (BAD_COUNTER)' in status.message
    _system(feed, 1.02, EcuState.MANUAL, Reason.OVERRIDE, OVERRIDE=1)
    feed.send('VEHICLE_STATE', {'SPEED': 1.0}, 1.02)
    status = core.status(1.03)
    assert status.level == LEVEL_WARN and 'override' in status.message


def test_the_system_cmd_counter_of_other_senders_is_tracked():
    core = BridgeCore(CODEC)
    core.on_frame(CODEC.encode('SYSTEM_CMD', {'REQUEST': 0}, 11), 1.0)
    assert core.last_system_cmd_counter == 11
