"""The bench's topic names and frame, ROS-free (no rclpy): for code that reads or writes
recordings without a ROS graph (eco_bag). `eco_common.topics` adds each topic's type and QoS
and is what nodes import."""
from __future__ import annotations

SPAT = '/spat'
# the signal as it ran, where the source is actuated (eco_common.signal_truth)
SPAT_TRUTH = '/spat/truth'
ODOM = '/vehicle/odom'
ACCEL = '/vehicle/accel'
TRAJECTORY = '/planning/trajectory'
# an out-of-process planner's plans (planner.plugin: external); the bench checks each and
# publishes it on TRAJECTORY (docs/PLANNERS.md, "Your planner as its own process")
EXTERNAL_TRAJECTORY = '/planning/external/trajectory'
PLANNING_STATUS = '/planning/status'
CONTROL_STATUS = '/control/status'
DBW_STATUS = '/dbw/status'
# the vehicle ahead on the ego's lane (eco_common.lead): a lead source in the bench, a
# perception or V2X stack in the car
LEAD = '/perception/lead'
# V2X (v2x_bridge): every datagram the bridge received, as bytes (eco_common.v2x_raw), and
# the bridge's counters, clock offset and source (JSON)
V2X_RAW = '/v2x/raw'
V2X_STATUS = '/v2x/status'
CLOCK = '/clock'
DBW_ENABLE_SERVICE = '/dbw/enable'

APPROACH_FRAME = 'approach'
