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


def test_a_forged_lead_over_dds_is_rejected_and_the_last_one_ages_into_braking(node):
    """/perception/lead from a second node over real DDS: a good report is taken, a NaN one
    and one behind the ego are rejected (counted, one throttled warning each), and the
    lead they did not replace is then lost and assumed braking, never free road."""
    import math

    from eco_common.lead import LOST, lead_to_msg, predict
    from eco_common.time_util import to_time_msg
    from nav_msgs.msg import Odometry
    from trajectory_msgs.msg import JointTrajectory

    from eco_common import topics

    other = rclpy.create_node('lead_forger')
    try:
        lead_pub = other.create_publisher(JointTrajectory, topics.LEAD, topics.qos_for(topics.LEAD))
        odom_pub = other.create_publisher(Odometry, topics.ODOM, topics.qos_for(topics.ODOM))

        def spin(seconds):
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.01)

        deadline = time.monotonic() + 5.0
        while lead_pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            spin(0.05)
        now = node.get_clock().now().nanoseconds * 1e-9
        odom = Odometry()
        odom.header.stamp = to_time_msg(now)
        odom.pose.pose.position.x = 50.0
        odom.twist.twist.linear.x = 8.0
        odom_pub.publish(odom)
        spin(0.2)
        good = predict(70.0, 8.0, 0.0, 4.6, now)
        lead_pub.publish(lead_to_msg(good))
        spin(0.2)
        assert node.core.leads.accepted == 1 and node.lead_rejected == 0
        forged = lead_to_msg(good)
        forged.points[0].positions = [math.nan, math.nan]
        lead_pub.publish(forged)
        lead_pub.publish(lead_to_msg(predict(30.0, 8.0, 0.0, 4.6, now)))   # behind the ego
        bad_frame = lead_to_msg(good)
        bad_frame.header.frame_id = 'map'
        lead_pub.publish(bad_frame)
        spin(0.3)
        assert node.lead_rejected == 3, node.core.leads.last_rejection
        # the NaN and the frame are refused as messages; the core judged the one behind
        assert node.core.leads.rejected == 1
        assert node.core.leads.last_rejection.startswith('lead rear 30.00 m is behind')
        later = node.get_clock().now().nanoseconds * 1e-9 + 1.0
        assumed = node.core.leads.assumed(later)
        assert assumed.status == LOST and assumed.lead.stamp == pytest.approx(now)
        assert assumed.lead.a[0] < 0
    finally:
        other.destroy_node()
