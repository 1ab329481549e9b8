"""Under use_sim_time the tracker keeps commanding the ECU on wall time (no /clock here)."""
from __future__ import annotations

import time

import rclpy
from dbw_can_bridge.codec import DbwCodec, Decoded
from dbw_can_bridge.transport import CanTransport, open_bus
from eco_control_pkg.node import EcoTrackerNode

CHANNEL = 'eco_control_sim_time_test'


def test_the_command_stream_does_not_wait_for_clock():
    rclpy.init(args=['--ros-args', '-p', 'can_interface:=virtual', '-p',
                     f'can_channel:={CHANNEL}', '-p', 'use_sim_time:=true'])
    node = EcoTrackerNode()
    listener = open_bus(CanTransport('virtual', CHANNEL))
    try:
        assert node.get_clock().now().nanoseconds == 0  # sim time, and no /clock at all
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.02)
        codec = DbwCodec()
        frames = []
        while (msg := listener.recv(0.0)) is not None:
            frames.append(codec.decode(msg))
        pedal = [f for f in frames if isinstance(f, Decoded) and f.name == 'THROTTLE_CMD']
        assert len(pedal) >= 40, len(pedal)  # ~50 Hz of wall time: the ECU stays fed
    finally:
        listener.shutdown()
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
