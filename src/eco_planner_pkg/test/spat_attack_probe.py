"""Probe process for test_spat_trust_attack: the real SPaT source, the ego vehicle, a recorder.

    spat_attack_probe.py SCENARIO SECONDS

It publishes the real signal (red now, green in 8 s; one plan, revision 0) at 10 Hz and
an ego state (s=100 m, v=10 m/s) at 50 Hz, and records /planning/status and the plans.
SCENARIO changes what else reaches /spat from this process (the attacker runs apart):
- 'real': nothing else;
- 'oversized': every real document is followed by a valid 100 KiB one;
- 'revision_back': revision 5; from 2 s on every other document has revision 4;
- 'stamp_back': after each real document, a green one stamped 0.5 s earlier (revision 1);
- 'schedule_change': from 2 s on every other document ends the red 6 s earlier, still
  revision 0 (two sources behind one publisher).
Prints one JSON document: the statuses (level, status, message, spat_revision) and, of the
last plan, its largest s and final v.
"""
from __future__ import annotations

import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from eco_common.plan_msg import msg_to_trajectory
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument, encode, to_dict
from eco_common.time_util import to_time_msg
from eco_planner_pkg.status import msg_to_values
from nav_msgs.msg import Odometry
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from eco_common import topics

RED_LEFT_S = 8.0


def signal(t_green: float, stamp: float, revision: int = 0) -> SpatDocument:
    events = (SignalEvent('red', t_green - 40.0, t_green, t_green, t_green),
              SignalEvent('green', t_green, t_green + 30, t_green + 30, t_green + 30),
              SignalEvent('yellow', t_green + 30, t_green + 33, t_green + 33, t_green + 33))
    return SpatDocument(1, revision, stamp, 160.0, (SignalGroup(1, events),))


def green_for_60s(stamp: float, revision: int) -> SpatDocument:
    ev = SignalEvent('green', stamp - 1.0, stamp + 60, stamp + 60, stamp + 60)
    return SpatDocument(1, revision, stamp, 160.0, (SignalGroup(1, (ev,)),))


def main(argv) -> int:
    scenario, seconds = argv[1], float(argv[2])
    rclpy.init()
    node = rclpy.create_node('spat_attack_probe')
    now = lambda: node.get_clock().now().nanoseconds * 1e-9  # noqa: E731
    spat = node.create_publisher(String, topics.SPAT, topics.qos_for(topics.SPAT))
    odom = node.create_publisher(Odometry, topics.ODOM, topics.qos_for(topics.ODOM))
    status, plans = [], []
    node.create_subscription(DiagnosticArray, topics.PLANNING_STATUS, status.append,
                             topics.qos_for(topics.PLANNING_STATUS))
    node.create_subscription(JointTrajectory, topics.TRAJECTORY, plans.append,
                             topics.qos_for(topics.TRAJECTORY))
    start = now()
    t_green = start + RED_LEFT_S + seconds  # red for the whole probe, and RED_LEFT_S beyond
    next_spat = next_odom = time.monotonic()
    sent = 0
    while now() - start < seconds:
        mono = time.monotonic()
        if mono >= next_odom:
            msg = Odometry()
            msg.header.stamp = to_time_msg(now())
            msg.header.frame_id = topics.APPROACH_FRAME
            msg.pose.pose.position.x = 100.0
            msg.twist.twist.linear.x = 10.0
            odom.publish(msg)
            next_odom += 0.02
        if mono >= next_spat:
            t = now()
            elapsed = t - start
            revision = 0
            green_at = t_green
            alternate = elapsed >= 2.0 and sent % 2 == 1  # from 2 s on, every other one
            if scenario == 'revision_back':
                revision = 4 if alternate else 5
            if scenario == 'schedule_change' and alternate:
                green_at = t_green - 6.0
            spat.publish(String(data=encode(signal(green_at, t, revision))))
            if scenario == 'oversized':
                padded = to_dict(green_for_60s(t, 1))
                padded['padding'] = 'x' * (100 * 1024)
                spat.publish(String(data=json.dumps(padded)))
            elif scenario == 'stamp_back':
                spat.publish(String(data=encode(green_for_60s(t - 0.5, 1))))
            sent += 1
            next_spat += 0.1
        rclpy.spin_once(node, timeout_sec=0.005)
    out = {'sent': sent, 'status': []}
    for m in status:
        st = m.status[0]
        values = msg_to_values(m)
        out['status'].append({'level': st.level[0] if isinstance(st.level, bytes)
                              else int(st.level), 'status': values['status'],
                              'message': st.message, 'spat_revision': values['spat_revision'],
                              't_arrival': values['t_arrival'], 'stamp': m.header.stamp.sec
                              + m.header.stamp.nanosec * 1e-9})
    out['t_green'] = t_green
    if plans:
        plan = msg_to_trajectory(plans[-1])
        out['last_plan'] = {'s_max': float(plan.s.max()), 'v_end': float(plan.v[-1])}
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps(out))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
