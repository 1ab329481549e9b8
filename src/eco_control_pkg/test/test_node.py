"""The node in-process, on python-can's virtual bus: parameters, status, shutdown frames."""
from __future__ import annotations

import time

import pytest
import rclpy
from dbw_can_bridge.codec import DbwCodec, Decoded
from dbw_can_bridge.protocol import Request
from dbw_can_bridge.transport import CanTransport, open_bus
from eco_control_pkg.node import EcoTrackerNode
from rclpy.parameter import Parameter

CHANNEL = 'eco_control_node_test'
CODEC = DbwCodec()


@pytest.fixture
def node():
    rclpy.init(args=['--ros-args', '-p', 'can_interface:=virtual',
                     '-p', f'can_channel:={CHANNEL}'])
    made = EcoTrackerNode()
    try:
        yield made
    finally:
        made.close()
        made.destroy_node()
        rclpy.try_shutdown()


def test_gains_change_live_and_start_up_parameters_are_refused(node):
    assert node.set_parameters([Parameter('kp_s', value=1.1)])[0].successful
    assert node.core.controller.config.gains.kp_s == 1.1
    assert not node.set_parameters([Parameter('kp_s', value=-1.0)])[0].successful  # range
    assert node.core.controller.config.gains.kp_s == 1.1
    refused = node.set_parameters([Parameter('delay_compensation_s', value=0.3)])[0]
    assert not refused.successful
    assert node.core.controller.config.delay_compensation_s == 0.2


def test_it_streams_neutral_frames_until_enabled_and_disables_on_close(node):
    listener = open_bus(CanTransport('virtual', CHANNEL))
    try:
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.02)
        seen = []
        while (msg := listener.recv(0.0)) is not None:
            seen.append(CODEC.decode(msg))
        pedal = [f for f in seen if isinstance(f, Decoded) and f.name == 'THROTTLE_CMD']
        assert len(pedal) >= 40  # ~50 Hz for 1 s, from the timer (no vehicle state here)
        assert all(f.signals['ENABLE'] == 0 and f.signals['PEDAL_CMD'] == 0 for f in pedal)
        counters = [f.counter for f in pedal]
        assert all((b - a) % 16 == 1 for a, b in zip(counters, counters[1:], strict=False))
        node.close()
        tail = []
        while (msg := listener.recv(0.1)) is not None:
            tail.append(CODEC.decode(msg))
        names = [f.name for f in tail]
        assert names[-3:] == ['THROTTLE_CMD', 'BRAKE_CMD', 'SYSTEM_CMD'], names
        assert tail[-1].signals['REQUEST'] == Request.DISABLE
        assert tail[-3].signals['ENABLE'] == 0 and tail[-2].signals['DECEL_CMD'] == 0
    finally:
        listener.shutdown()
