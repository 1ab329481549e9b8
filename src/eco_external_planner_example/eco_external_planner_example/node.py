"""external_planner: the example's ROS 2 node.

Subscribes to /vehicle/odom (nav_msgs/Odometry, sensor-data QoS) and /spat (std_msgs/String
holding eco_spat/1 JSON, reliable and transient-local), plans every 0.1 s and publishes
trajectory_msgs/JointTrajectory on /planning/external/trajectory (reliable): joint_names
['s'], one point per sample with positions [s], velocities [v], accelerations [a],
time_from_start relative to header.stamp, the planning time (ROS time). The bench checks
each plan against its contract before the tracker sees it.
"""
from __future__ import annotations

import rclpy
from builtin_interfaces.msg import Duration, Time
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from eco_external_planner_example.planning import Settings, phases, plan

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _time(t: float) -> Time:
    sec = int(t // 1)
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def _duration(t: float) -> Duration:
    sec = int(t // 1)
    return Duration(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


class ExternalPlanner(Node):
    def __init__(self):
        super().__init__('external_planner')
        self.settings = Settings(
            v_target=self.declare_parameter('v_target', 10.0).value,
            stop_line=self.declare_parameter('stop_line', 160.0).value)
        self.odom = None
        self.events = None
        self.pub = self.create_publisher(JointTrajectory, '/planning/external/trajectory',
                                         RELIABLE)
        self.create_subscription(Odometry, '/vehicle/odom', self.on_odom,
                                 qos_profile_sensor_data)
        self.create_subscription(String, '/spat', self.on_spat, LATCHED)
        self.create_timer(0.1, self.tick)

    def on_odom(self, msg: Odometry):
        self.odom = (msg.pose.pose.position.x, msg.twist.twist.linear.x)

    def on_spat(self, msg: String):
        try:
            self.events = phases(msg.data)
        except (ValueError, KeyError, TypeError) as err:
            self.get_logger().warning(f'SPaT ignored: {err}', throttle_duration_sec=1.0)

    def tick(self):
        if self.odom is None:
            return
        now = self.get_clock().now().nanoseconds * 1e-9
        ts, ss, vs, as_ = plan(now, *self.odom, self.events, self.settings)
        msg = JointTrajectory()
        msg.header.stamp = _time(now)
        msg.header.frame_id = 'approach'
        msg.joint_names = ['s']
        msg.points = [JointTrajectoryPoint(positions=[s], velocities=[v], accelerations=[a],
                                           time_from_start=_duration(t - now))
                      for t, s, v, a in zip(ts, ss, vs, as_, strict=True)]
        self.pub.publish(msg)


def main(args=None):
    rclpy.init(args=args)
    node = ExternalPlanner()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
