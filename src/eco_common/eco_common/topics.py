"""Topic names and their QoS, in one table that producers, consumers and the recorder share.

The QoS choice per topic is deliberate:
- high-rate vehicle feedback is sensor data: best effort, shallow, latest wins;
- plans and status are reliable, so a cycle is never silently lost to the recorder;
- SPaT is reliable and transient-local: a late-joining planner gets the current document;
  so is the signal truth (/spat/truth), for a late-joining judge.
"""
from __future__ import annotations

from dataclasses import dataclass

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from eco_common.topic_names import (  # noqa: F401 - the names are part of this table
    ACCEL,
    APPROACH_FRAME,
    CLOCK,
    CONTROL_STATUS,
    DBW_ENABLE_SERVICE,
    DBW_STATUS,
    EXTERNAL_TRAJECTORY,
    LEAD,
    ODOM,
    PLANNING_STATUS,
    SPAT,
    SPAT_TRUTH,
    TRAJECTORY,
    V2X_RAW,
    V2X_STATUS,
)

SENSOR = qos_profile_sensor_data
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)

# every datagram for the bag: a burst (an OBU forwarding several RSUs) must not overrun
# the recorder, and those received before the recorder matched the topic (it looks every
# 0.5 s) must still reach it, or a re-decoding starts from another state than the bridge's
RAW_DEPTH = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       history=HistoryPolicy.KEEP_LAST)


@dataclass(frozen=True)
class TopicSpec:
    name: str
    type_name: str  # 'pkg/msg/Type'
    qos: QoSProfile


TOPICS: dict[str, TopicSpec] = {
    spec.name: spec for spec in (
        TopicSpec(SPAT, 'std_msgs/msg/String', LATCHED),
        # every tick; a late joiner gets the phase in force (the recorder has them all)
        TopicSpec(SPAT_TRUTH, 'std_msgs/msg/String', LATCHED),
        TopicSpec(ODOM, 'nav_msgs/msg/Odometry', SENSOR),
        TopicSpec(ACCEL, 'geometry_msgs/msg/AccelStamped', SENSOR),
        # high-rate feedback judged by its age (eco_common.lead.LeadInput), never waited for
        TopicSpec(LEAD, 'trajectory_msgs/msg/JointTrajectory', SENSOR),
        TopicSpec(TRAJECTORY, 'trajectory_msgs/msg/JointTrajectory', RELIABLE),
        # every datagram, for the bag and replay: none may be lost to the recorder
        TopicSpec(V2X_RAW, 'std_msgs/msg/UInt8MultiArray', RAW_DEPTH),
        # the bridge's state (counters, clock offset, source) for a late joiner
        TopicSpec(V2X_STATUS, 'std_msgs/msg/String', LATCHED),
        TopicSpec(EXTERNAL_TRAJECTORY, 'trajectory_msgs/msg/JointTrajectory', RELIABLE),
        TopicSpec(PLANNING_STATUS, 'diagnostic_msgs/msg/DiagnosticArray', RELIABLE),
        TopicSpec(CONTROL_STATUS, 'diagnostic_msgs/msg/DiagnosticArray', RELIABLE),
        TopicSpec(DBW_STATUS, 'diagnostic_msgs/msg/DiagnosticArray', RELIABLE),
    )
}


def qos_for(topic: str) -> QoSProfile:
    """QoS of a bench topic; unknown topics get the reliable profile."""
    spec = TOPICS.get(topic)
    return spec.qos if spec else RELIABLE
