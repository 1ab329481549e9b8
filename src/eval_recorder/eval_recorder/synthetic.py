"""Synthetic runs for tests and benchmarks: real messages, real serialization, real bags.

A reference motion (a function of time) is published as the plans (every `plan_period`
a plan from the reference over the horizon) and, shifted by `offset_s`, as the executed
odometry; SPaT is an eco_spat/1 document with one red -> green -> yellow cycle. Nothing
is mocked: messages go through rclpy.serialization into BagWriter, and each topic's offered
QoS is the one the recorder would store for the bench's QoS table.

It lives beside the recorder because it writes what the recorder writes, with the same
rclpy conversions (eco_bag itself is ROS-free); eco_eval's tests, eval_recorder's replay tests
and eco_bringup's evaluator benchmark use it.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eco_bag.mcap_bag import BagOptions, BagWriter, TopicInfo
from eco_common.plan_msg import trajectory_to_msg
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument, encode
from eco_common.time_util import to_time_msg
from eco_common.trajectory import Trajectory
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from eco_common import topics as T
from eval_recorder.qos_profiles import profile_to_dict

Motion = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def cruise(v: float, s0: float = -10.0, t0: float = 0.0) -> Motion:
    """Constant speed v; s = s0 at t0."""
    def motion(t):
        t = np.asarray(t, float)
        return s0 + v * (t - t0), np.full_like(t, v), np.zeros_like(t)
    return motion


def stop_and_go(v: float = 5.0, s0: float = -10.0, stop_at: float = 158.0,
                wait: float = 20.0, decel: float = 1.0, accel: float = 1.0) -> Motion:
    """Cruise at v, brake at `decel` to a stop at `stop_at`, wait, accelerate back to v."""
    brake_dist = v * v / (2 * decel)
    t_brake = (stop_at - brake_dist - s0) / v
    t_stop = t_brake + v / decel
    t_go = t_stop + wait
    t_cruise = t_go + v / accel

    def motion(t):
        t = np.asarray(t, float)
        s = np.empty_like(t)
        vel = np.empty_like(t)
        a = np.zeros_like(t)
        p1 = t < t_brake
        s[p1] = s0 + v * t[p1]
        vel[p1] = v
        p2 = (t >= t_brake) & (t < t_stop)
        dt = t[p2] - t_brake
        s[p2] = s0 + v * t_brake + v * dt - 0.5 * decel * dt ** 2
        vel[p2] = v - decel * dt
        a[p2] = -decel
        p3 = (t >= t_stop) & (t < t_go)
        s[p3] = stop_at
        vel[p3] = 0.0
        p4 = (t >= t_go) & (t < t_cruise)
        dt = t[p4] - t_go
        s[p4] = stop_at + 0.5 * accel * dt ** 2
        vel[p4] = accel * dt
        a[p4] = accel
        p5 = t >= t_cruise
        s[p5] = stop_at + 0.5 * v * v / accel + v * (t[p5] - t_cruise)
        vel[p5] = v
        return s, vel, a
    return motion


@dataclass(frozen=True)
class SignalTiming:
    red_start: float = 0.0       # relative to the run start
    red_s: float = 34.8
    green_s: float = 55.1
    yellow_s: float = 3.2
    extension_s: float = 0.0     # red extension announced at extension_at
    extension_at: float | None = None


def spat_document(timing: SignalTiming, base: float, revision: int, stamp: float,
                  stop_line: float, extended: bool) -> SpatDocument:
    red_end = base + timing.red_start + timing.red_s + (timing.extension_s if extended else 0)
    events = []
    start = base + timing.red_start
    for _cycle in range(2):
        green_end = red_end + timing.green_s
        yellow_end = green_end + timing.yellow_s
        events += [SignalEvent('red', start, red_end, red_end, red_end),
                   SignalEvent('green', red_end, green_end, green_end, green_end),
                   SignalEvent('yellow', green_end, yellow_end, yellow_end, yellow_end)]
        start = yellow_end
        red_end = start + timing.red_s
    return SpatDocument(1, revision, stamp, stop_line, (SignalGroup(1, tuple(events)),))


def _planner_status(stamp: float, fallback: bool = False) -> DiagnosticArray:
    arr = DiagnosticArray()
    arr.header.stamp = to_time_msg(stamp)
    values = {'plugin': 'synthetic', 'solve_ms': '2.5', 'status': 'ok', 'fallback': 'false'}
    if fallback:   # as the planner cycle reports a plan the bench replaced
        values.update(status='fallback:contract:crosses_on_stop(synthetic)', fallback='true',
                      fallback_by='bench')
    arr.status = [DiagnosticStatus(name='planner', values=[
        KeyValue(key=k, value=v) for k, v in values.items()])]
    return arr


def _qos(topic: str) -> tuple[dict, ...]:
    return (profile_to_dict(T.qos_for(topic)),)


def write_synthetic_run(directory: str | Path, *, duration: float = 40.0, base: float = 1000.0,
                        reference: Motion | None = None, executed: Motion | None = None,
                        offset_s: float = 0.0, odom_rate: float = 50.0,
                        plan_period: float = 0.1, horizon: float = 20.0, plan_dt: float = 0.1,
                        spat_rate: float = 10.0, timing: SignalTiming | None = None,
                        stop_line: float = 160.0, card: dict | None = None,
                        options: BagOptions | None = None, fallback_every: int = 0) -> Path:
    """Write a run directory; times are ROS seconds `base + t`. Returns the directory.
    fallback_every k > 0: every k-th planner cycle reports a contract fallback."""
    directory = Path(directory)
    reference = reference or cruise(8.0)
    executed = executed or reference
    timing = timing or SignalTiming()
    metadata, attachments = {}, []
    if card is not None:
        text = yaml.safe_dump(card, sort_keys=False)
        metadata['eco_card'] = {'yaml': text, 'name': str(card.get('name', 'synthetic')),
                                'run_kind': str(card.get('run', {}).get('kind', ''))}
        attachments.append(('card.yaml', 'application/yaml', text.encode()))
    bag = BagWriter(directory, options or BagOptions(), metadata, attachments)
    for topic, type_name in ((T.ODOM, 'nav_msgs/msg/Odometry'),
                             (T.ACCEL, 'geometry_msgs/msg/AccelStamped'),
                             (T.TRAJECTORY, 'trajectory_msgs/msg/JointTrajectory'),
                             (T.SPAT, 'std_msgs/msg/String'),
                             (T.PLANNING_STATUS, 'diagnostic_msgs/msg/DiagnosticArray')):
        bag.add_topic(TopicInfo(topic, type_name, _qos(topic)))
    events: list[tuple[float, str, bytes]] = []
    t_odom = np.arange(0.0, duration, 1.0 / odom_rate)
    s, v, a = executed(t_odom)
    for k, t in enumerate(t_odom):
        stamp = to_time_msg(base + t)
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = T.APPROACH_FRAME
        odom.pose.pose.position.x = float(s[k] + offset_s)
        odom.twist.twist.linear.x = float(v[k])
        events.append((t, T.ODOM, serialize_message(odom)))
        acc = AccelStamped()
        acc.header.stamp = stamp
        acc.header.frame_id = T.APPROACH_FRAME
        acc.accel.linear.x = float(a[k])
        events.append((t, T.ACCEL, serialize_message(acc)))
    for cycle, t in enumerate(np.arange(0.0, duration, plan_period)):
        tp = t + np.arange(0.0, horizon + 1e-9, plan_dt)
        ps, pv, pa = reference(tp)
        plan = Trajectory.from_arrays(base + tp, ps, pv, pa, base + t, 'synthetic')
        events.append((t, T.TRAJECTORY, serialize_message(trajectory_to_msg(plan))))
        fallback = fallback_every > 0 and cycle % fallback_every == 0
        events.append((t, T.PLANNING_STATUS,
                       serialize_message(_planner_status(base + t, fallback))))
    for t in np.arange(0.0, duration, 1.0 / spat_rate):
        extended = timing.extension_at is not None and t >= timing.extension_at
        doc = spat_document(timing, base, 1 if extended else 0, base + t, stop_line, extended)
        events.append((t, T.SPAT, serialize_message(String(data=encode(doc)))))
    events.sort(key=lambda e: e[0])
    for t, topic, data in events:
        ns = int(round((base + t) * 1e9))
        bag.write(topic, data, ns, ns)
    bag.close()
    return directory
