"""ECU sim and bridge as separate processes, with a probe as tracker, in an isolated namespace."""
import json
import sys

import pytest


def _run_pair(net, interface, channel):
    env = {'ECO_CAN_INTERFACE': interface, 'ECO_CAN_CHANNEL': channel}
    ecu = net.popen(net.python('-m', 'dbw_can_bridge.ecu_sim'), env=env,
                    stdout=None, stderr=None)
    bridge = net.popen(net.python('-m', 'dbw_can_bridge.bridge_node'), env=env)
    try:
        probe = net.run(net.python('-m', 'dbw_can_bridge.bridge_probe'), env=env, timeout=120)
        assert probe.returncode == 0, probe.stderr[-3000:]
        assert ecu.poll() is None and bridge.poll() is None, 'a process died'
        return json.loads(probe.stdout.strip().splitlines()[-1])
    finally:
        assert net.stop(bridge) in (0, -2, 130), 'bridge did not exit cleanly on SIGINT'
        assert net.stop(ecu) == 0, 'ECU sim did not exit cleanly on SIGINT'


def _check(result):
    print(json.dumps(result), file=sys.stderr)
    assert result['odom_seen'] and result['ready']
    refused, why = result['enable_without_tracker']
    assert not refused and 'refused' in why and result['state_without_tracker'] == 0
    # held at the run-up point until ACTIVE
    assert result['held_x'] == [-10.0] and result['held_v'] == [5.0]
    assert result['frame_ids'] == ['approach']
    assert result['enable'][0], result['enable']
    assert result['moved_m'] > 5.0  # the dynamics run once ACTIVE
    assert 'ACTIVE' in result['status_active']
    assert result['disable'][0], result['disable']
    assert result['final_state'] == 1  # READY, braking to a stop
    assert result['status_final']['state'] == 'READY'
    # DISABLE_CMD; TIMEOUT when the probe (a Python tracker stand-in) missed its 20 ms
    # period on an overloaded host, which the ECU then rightly treats as a lost controller
    assert result['status_final']['reason'] in ('DISABLE_CMD', 'TIMEOUT')
    for key in ('rx_bad_crc', 'rx_bad_counter', 'timeouts', 'report_age_ms', 'enabled'):
        assert key in result['status_final']
    # odometry matches the ECU frames: every speed is a VEHICLE_STATE speed and every
    # position is the ODOMETRY distance extrapolated by that speed
    assert result['unmatched'] <= 0.02 * result['odom_count']
    assert result['matched'] > 200
    # kernel receive times on both sides: only the microsecond skew between two sockets
    # and float rounding remain (a wrong ODOMETRY frame would be 0.1 m)
    assert result['max_pos_err'] < 0.005
    assert result['probe_rejected'] == 0


@pytest.mark.multiprocess
@pytest.mark.slow
def test_ecu_sim_and_bridge_over_udp_multicast(isolated_net):
    _check(_run_pair(isolated_net, 'udp_multicast', '239.74.163.2'))


@pytest.mark.multiprocess
@pytest.mark.vcan
def test_ecu_sim_and_bridge_over_vcan0(vcan_net):
    _check(_run_pair(vcan_net, 'socketcan', 'vcan0'))


@pytest.mark.multiprocess
def test_bridge_with_a_bad_transport_parameter_exits_2_with_the_reason(isolated_net):
    done = isolated_net.run(isolated_net.python(
        '-m', 'dbw_can_bridge.bridge_node', '--ros-args', '-p', 'can_interface:=pcan'),
        timeout=60)
    assert done.returncode == 2
    assert 'can_interface' in done.stderr and 'socketcan' in done.stderr


STATUS_PROBE = '''
import json, rclpy, time
from diagnostic_msgs.msg import DiagnosticArray
from eco_common import topics
rclpy.init()
node = rclpy.create_node('dbw_status_probe')
got = []
node.create_subscription(DiagnosticArray, topics.DBW_STATUS, got.append,
                         topics.qos_for(topics.DBW_STATUS))
end = time.monotonic() + 30
while not got and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
st = got[0].status[0] if got else None
print(json.dumps(None if st is None else {
    'name': st.name, 'level': int.from_bytes(st.level, 'little'), 'message': st.message,
    'values': {kv.key: kv.value for kv in st.values}}))
'''


@pytest.mark.multiprocess
def test_bridge_without_an_ecu_reports_a_report_timeout_error(isolated_net):
    env = {'ECO_CAN_INTERFACE': 'udp_multicast', 'ECO_CAN_CHANNEL': '239.74.163.2'}
    isolated_net.popen(isolated_net.python('-m', 'dbw_can_bridge.bridge_node'), env=env)
    done = isolated_net.run(isolated_net.python('-c', STATUS_PROBE), env=env, timeout=60)
    status = json.loads(done.stdout.strip().splitlines()[-1])
    assert status is not None, done.stderr[-2000:]
    assert status['name'] == 'dbw' and status['level'] == 2  # ERROR
    assert 'VEHICLE_STATE timeout (never received)' in status['message']
    assert status['values']['state'] == '' and status['values']['report_age_ms'] == 'inf'
