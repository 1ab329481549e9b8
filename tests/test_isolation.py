"""The isolated multi-process harness: real DDS and real python-can across processes."""
from __future__ import annotations

import textwrap

import pytest

pytestmark = pytest.mark.multiprocess

PUBLISHER = textwrap.dedent('''
    import rclpy, time
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('iso_pub')
    pub = node.create_publisher(String, 'iso_chatter', 10)
    deadline = time.monotonic() + 20
    i = 0
    while time.monotonic() < deadline:
        pub.publish(String(data=f'msg {i}'))
        i += 1
        rclpy.spin_once(node, timeout_sec=0.05)
''')

SUBSCRIBER = textwrap.dedent('''
    import rclpy, time
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('iso_sub')
    got = []
    node.create_subscription(String, 'iso_chatter', lambda m: got.append(m.data), 10)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and len(got) < 10:
        rclpy.spin_once(node, timeout_sec=0.1)
    print('received', len(got), got[-1] if got else '')
''')


def test_namespace_has_only_loopback(isolated_net):
    names = set(isolated_net.interfaces())
    assert 'lo' in names
    assert names <= {'lo', 'vcan0'}, f'unexpected interfaces in the test namespace: {names}'
    routes = isolated_net.run(['ip', 'route', 'show']).stdout
    assert '224.0.0.0/4 dev lo' in routes


def test_rclpy_messages_cross_processes(isolated_net):
    pub = isolated_net.popen(isolated_net.python('-c', PUBLISHER))
    result = isolated_net.run(isolated_net.python('-c', SUBSCRIBER), timeout=40)
    isolated_net.stop(pub)
    assert result.returncode == 0, result.stderr
    count = int(result.stdout.split()[1])
    assert count >= 10, result.stdout + result.stderr


CAN_RECEIVER = textwrap.dedent('''
    import can, sys
    bus = can.Bus(interface=sys.argv[1], channel=sys.argv[2])
    print('ready', flush=True)
    ids = []
    while len(ids) < 5:
        msg = bus.recv(10)
        if msg is None:
            break
        ids.append((msg.arbitration_id, bytes(msg.data).hex()))
    bus.shutdown()
    print(ids)
''')

CAN_SENDER = textwrap.dedent('''
    import can, sys, time
    bus = can.Bus(interface=sys.argv[1], channel=sys.argv[2])
    for i in range(5):
        bus.send(can.Message(arbitration_id=0x1A0 + i, data=bytes([i] * 8), is_extended_id=False))
        time.sleep(0.05)
    bus.shutdown()
''')


def _exchange_can_frames(net, interface: str, channel: str):
    import subprocess
    rx = net.popen(net.python('-c', CAN_RECEIVER, interface, channel),
                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert rx.stdout.readline().strip() == 'ready', rx.stderr.read()
    tx = net.run(net.python('-c', CAN_SENDER, interface, channel), timeout=30)
    assert tx.returncode == 0, tx.stderr
    out, err = rx.communicate(timeout=20)
    expected = [(0x1A0 + i, bytes([i] * 8).hex()) for i in range(5)]
    assert out.strip() == str(expected), out + err


def test_python_can_frames_cross_processes_udp_multicast(isolated_net):
    from dbw_can_bridge.transport import UDP_MULTICAST_IPV4_GROUP
    _exchange_can_frames(isolated_net, 'udp_multicast', UDP_MULTICAST_IPV4_GROUP)


@pytest.mark.vcan
def test_python_can_frames_cross_processes_socketcan(vcan_net):
    _exchange_can_frames(vcan_net, 'socketcan', 'vcan0')
