"""Trajectory <-> trajectory_msgs/JointTrajectory, the /planning/trajectory wire format.

joint_names ['s']; one point per sample with positions [s], velocities [v],
accelerations [a]; time_from_start is relative to header.stamp, which is the planning time.
"""
from __future__ import annotations

import numpy as np
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from eco_common.time_util import to_duration_msg, to_sec, to_time_msg
from eco_common.trajectory import Trajectory

FRAME_ID = 'approach'
JOINT = 's'


def trajectory_to_msg(traj: Trajectory) -> JointTrajectory:
    msg = JointTrajectory()
    msg.header.stamp = to_time_msg(traj.stamp)
    msg.header.frame_id = FRAME_ID
    msg.joint_names = [JOINT]
    points = []
    for t, s, v, a in zip(traj.t, traj.s, traj.v, traj.a, strict=True):
        p = JointTrajectoryPoint()
        p.positions = [float(s)]
        p.velocities = [float(v)]
        p.accelerations = [float(a)]
        p.time_from_start = to_duration_msg(float(t) - traj.stamp)
        points.append(p)
    msg.points = points
    return msg


def msg_to_trajectory(msg: JointTrajectory, planner: str = '') -> Trajectory:
    """Inverse of trajectory_to_msg (times come back as absolute ROS times, to 1 ns)."""
    if list(msg.joint_names) != [JOINT]:
        raise ValueError(f'expected joint_names [{JOINT!r}], got {list(msg.joint_names)}')
    stamp = to_sec(msg.header.stamp)
    n = len(msg.points)
    t = np.empty(n)
    s = np.empty(n)
    v = np.empty(n)
    a = np.empty(n)
    for i, p in enumerate(msg.points):
        t[i] = stamp + to_sec(p.time_from_start)
        s[i] = p.positions[0]
        v[i] = p.velocities[0] if len(p.velocities) else np.nan
        a[i] = p.accelerations[0] if len(p.accelerations) else 0.0
    return Trajectory.from_arrays(t, s, v, a, stamp, planner)
