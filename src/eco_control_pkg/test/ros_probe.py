"""A stand-in planner and status recorder for the multi-process tests (run as a script).

    python ros_probe.py DURATION_S [enable]

With `enable` (the tracker then runs with auto_enable false) it calls the bridge's
/dbw/enable service once the tracker subscribes to /planning/trajectory and reports
ENGAGING, so the vehicle only starts once this probe is connected (DDS discovery can take
seconds on a loaded machine). It watches /control/status; from the first status with
s >= 0 (t0) it publishes a scenario-1 eco plan (reference_plans.synthetic_eco_plan: a
smooth slow-down that reaches the stop line as the 34.8 s red ends, the shape of the
optimization planner's plan) on /planning/trajectory every 0.1 s, cut to start at the
publication time, as the rolling-horizon planner would. The tracker package does not
import the planner; the real planners' plans are tracked in eco_bringup's tests. After
`duration` seconds it prints one JSON summary line of what the tracker reported.
"""
from __future__ import annotations

import json
import sys

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from eco_common.plan_msg import trajectory_to_msg
from eco_common.time_util import to_sec
from eco_common.trajectory import Trajectory
from eco_control_pkg.reference_plans import synthetic_eco_plan
from rclpy.node import Node
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory

from eco_common import topics


class Probe(Node):
    def __init__(self, duration: float, enable: bool):
        super().__init__('tracker_probe')
        self.duration = duration
        self.enable_client = self.create_client(SetBool, topics.DBW_ENABLE_SERVICE) \
            if enable else None
        self.enable_future = None
        self.relative_plan = synthetic_eco_plan()
        self.plan: Trajectory | None = None
        self.rows: list[dict] = []
        self.pub = self.create_publisher(JointTrajectory, topics.TRAJECTORY,
                                         topics.qos_for(topics.TRAJECTORY))
        self.create_subscription(DiagnosticArray, topics.CONTROL_STATUS, self._on_status,
                                 topics.qos_for(topics.CONTROL_STATUS))
        self.create_timer(0.1, self._publish_plan)
        self.start = self._now()
        self.done = False

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_status(self, msg: DiagnosticArray):
        status = msg.status[0]
        row = {kv.key: kv.value for kv in status.values}
        row['_name'] = status.name
        row['_level'] = int.from_bytes(status.level, 'little') \
            if isinstance(status.level, bytes) else int(status.level)
        self.rows.append(row)
        if self.enable_client is not None and self.enable_future is None \
                and row.get('mode') == 'ENGAGING' and self.pub.get_subscription_count() > 0 \
                and self.enable_client.service_is_ready():
            self.enable_future = self.enable_client.call_async(SetBool.Request(data=True))
        if self.plan is None and row.get('mode') not in ('WAIT_ECU', 'ENGAGING') \
                and float(row['s']) >= 0.0:
            # t0 from the status' own stamp and position, not from when it arrived here:
            # under load DDS delivery can be late, and the plan would start that late.
            s, v = float(row['s']), max(float(row['v']), 0.1)
            t0 = to_sec(msg.header.stamp) - s / v
            rel = self.relative_plan
            self.plan = Trajectory.from_arrays(rel.t + t0, rel.s, rel.v, rel.a, t0, rel.planner)

    def _publish_plan(self):
        now = self._now()
        if now - self.start > self.duration:
            self.done = True
        if self.plan is None or now >= self.plan.end_time:
            return
        cut = self.plan.window(now, self.plan.end_time)
        self.pub.publish(trajectory_to_msg(Trajectory.from_arrays(
            cut.t, cut.s, cut.v, cut.a, now, cut.planner)))

    def summary(self) -> dict:
        rows = self.rows
        tracking = [r for r in rows if r.get('mode') == 'TRACKING']
        e_s = np.array([float(r['e_s']) for r in tracking]) if tracking else np.zeros(0)
        ages = np.array([float(r['state_age_ms']) for r in rows
                         if r.get('mode') not in ('WAIT_ECU', 'ENGAGING')
                         and r['state_age_ms'] != 'nan'])
        return {
            'statuses': len(rows),
            'names': sorted({r['_name'] for r in rows}),
            'keys': sorted(set(rows[0]) - {'_name', '_level'}) if rows else [],
            'modes': sorted({r['mode'] for r in rows}),
            'tracking': len(tracking),
            'tracking_errors': sorted({r['error'] for r in tracking if r['error']}),
            'tracking_max_level': max((r['_level'] for r in tracking), default=-1),
            'rmse_s': float(np.sqrt(np.mean(e_s ** 2))) if e_s.size else None,
            'max_abs_e_s': float(np.max(np.abs(e_s))) if e_s.size else None,
            'final_s': float(rows[-1]['s']) if rows else None,
            'state_age_ms_p50': float(np.percentile(ages, 50)) if ages.size else None,
            'state_age_ms_p99': float(np.percentile(ages, 99)) if ages.size else None,
            'state_age_ms_max': float(np.max(ages)) if ages.size else None,
            'max_plan_age_ms': max((float(r['plan_age_ms']) for r in tracking), default=None),
            'triggers': {trig: sum(1 for r in rows if r['trigger'] == trig)
                         for trig in sorted({r['trigger'] for r in rows})},
            'state_age_ms_p99_by_trigger': {
                trig: float(np.percentile([float(r['state_age_ms']) for r in rows
                                           if r['trigger'] == trig
                                           and r['state_age_ms'] != 'nan'] or [0.0], 99))
                for trig in sorted({r['trigger'] for r in rows})},
            'max_command_gap_ms': float(rows[-1]['max_command_gap_ms']) if rows else None,
            'enable_response': (self.enable_future.result().message
                                if self.enable_future is not None and self.enable_future.done()
                                else None),
        }


def main():
    duration = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    rclpy.init()
    probe = Probe(duration, enable='enable' in sys.argv[2:])
    try:
        while rclpy.ok() and not probe.done:
            rclpy.spin_once(probe, timeout_sec=0.1)
        print('PROBE ' + json.dumps(probe.summary()), flush=True)
    finally:
        probe.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
