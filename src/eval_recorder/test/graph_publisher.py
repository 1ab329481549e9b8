"""A publisher process for the live-graph tests: deterministic messages on bench topics.

usage: graph_publisher.py GROUP COUNT RATE [DUMP]
With DUMP, messages are serialized here (rclpy.serialization.serialize_message), published
as those raw bytes and the bytes are pickled to DUMP ({topic: [bytes]}), so a test can
compare the recording byte for byte with what was sent. (serialize_message leaves CDR
padding bytes uninitialised, so re-serializing in another process is not byte-stable.)
GROUP 'vehicle' publishes /vehicle/odom and /vehicle/accel (sensor-data QoS), 'planning'
publishes /planning/trajectory (reliable) and /spat (reliable, transient local). Message i
of a topic is `make_message(topic, i)`, so the test can rebuild exactly what was sent.
Publishing starts once the recorder's subscription has matched on every topic.
"""
from __future__ import annotations

import pickle
import sys
import time

import numpy as np
from eco_common.time_util import to_time_msg

from eco_common import topics as T

GROUPS = {'vehicle': (T.ODOM, T.ACCEL), 'planning': (T.TRAJECTORY, T.SPAT), 'odom': (T.ODOM,)}


def make_message(topic: str, i: int):
    if topic == T.ODOM:
        from nav_msgs.msg import Odometry
        msg = Odometry()
        msg.header.stamp = to_time_msg(1000.0 + i * 0.01)
        msg.header.frame_id = T.APPROACH_FRAME
        msg.pose.pose.position.x = -10.0 + 0.05 * i
        msg.twist.twist.linear.x = 5.0
        msg.pose.covariance = [float(i % 7)] * 36
        return msg
    if topic == T.ACCEL:
        from geometry_msgs.msg import AccelStamped
        msg = AccelStamped()
        msg.header.stamp = to_time_msg(1000.0 + i * 0.01)
        msg.accel.linear.x = 0.001 * i
        return msg
    if topic == T.TRAJECTORY:
        from eco_common.plan_msg import trajectory_to_msg
        from eco_common.trajectory import Trajectory
        t = 1000.0 + i * 0.1 + np.arange(0, 5.0, 0.1)
        return trajectory_to_msg(Trajectory.from_arrays(t, 5.0 * (t - 1000.0), np.full(len(t), 5.0),
                                                        np.zeros(len(t)), t[0]))
    if topic == T.SPAT:
        from std_msgs.msg import String
        return String(data=f'{{"schema": "eco_spat/1", "revision": {i}}}')
    raise KeyError(topic)


def main():
    import rclpy
    from rclpy.qos import ReliabilityPolicy
    from rclpy.serialization import serialize_message

    group, count, rate = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    dump = sys.argv[4] if len(sys.argv) > 4 else None
    sent: dict[str, list[bytes]] = {}
    rclpy.init()
    node = rclpy.create_node(f'graph_publisher_{group}')
    pubs = {topic: node.create_publisher(type(make_message(topic, 0)), topic, T.qos_for(topic))
            for topic in GROUPS[group]}
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print('no subscriber matched', flush=True)
            return 3
        time.sleep(0.05)
    time.sleep(0.3)  # matched on our side; give the other side time to match too
    start = time.monotonic()
    for i in range(count):
        for topic, pub in pubs.items():
            msg = make_message(topic, i)
            if dump:
                msg = serialize_message(msg)
                sent.setdefault(topic, []).append(msg)
            pub.publish(msg)
        wait = start + (i + 1) / rate - time.monotonic()
        if wait > 0:
            time.sleep(wait)
    if dump:
        with open(dump, 'wb') as handle:
            pickle.dump(sent, handle)
    print(f'done {count}', flush=True)
    from rclpy.duration import Duration
    for topic, pub in pubs.items():  # keep the writers until every reliable sample is acked
        if T.qos_for(topic).reliability == ReliabilityPolicy.RELIABLE and \
                not pub.wait_for_all_acked(Duration(seconds=30)):
            print(f'{topic}: not acknowledged in 30 s', flush=True)
            return 4
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
