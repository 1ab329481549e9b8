"""eco_planner_node: the rolling-horizon planner around one plugin.

Every replan_period it takes the latest ego state (/vehicle/odom s and v, /vehicle/accel a)
and the latest SPaT document, calls the plugin, and publishes the plan on
/planning/trajectory and a report on /planning/status. The plugin (and its solver) is built
once, here at start-up; the timer callback only plans.

Input rules:
- no ego state, or an ego state older than ego_timeout: no plan, an ERROR status;
- no SPaT, an invalid SPaT document (the latest message failed validation), or a document
  whose stamp is older than spat_timeout: the plugin gets an unavailable SignalView and
  plans a stop at the stop line (WARN status);
- the latest valid document always replaces the previous one (a red extension is seen at
  once; nothing of the old timing is kept).
"""
from __future__ import annotations

import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray
from eco_common.node_main import run_node
from eco_common.params import ParameterError, ParamSpec, declare_all
from eco_common.plan_msg import trajectory_to_msg
from eco_common.spat_codec import SpatDocument, SpatError, decode
from eco_common.time_util import to_sec
from eco_common.trajectory import EgoState, Trajectory
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from eco_common import topics
from eco_planner_pkg.plugin_api import (
    DEFAULT_GREEN_START_MARGIN,
    META_CASE,
    META_FALLBACK,
    META_STATUS,
    META_T_ARRIVAL,
    META_V_ARRIVAL,
    PlannerPlugin,
    SignalView,
)
from eco_planner_pkg.registry import UnknownPlannerError, planner_class
from eco_planner_pkg.replan_start import ContinuityConfig, replan_start
from eco_planner_pkg.status import PlannerReport, report_to_msg

OK, WARN, ERROR = 0, 1, 2

NODE_PARAMS = (
    ParamSpec('planner', 'optimization', 'planner plugin (entry point in eco_planner.planners)',
              read_only=True),
    ParamSpec('replan_period', 0.1, 'δ: time between two plans (s)', 0.01, 10.0, read_only=True),
    ParamSpec('dt', 0.1, 'Δt: sample step of the plans (s)', 0.01, 1.0, read_only=True),
    ParamSpec('spat_timeout', 1.0, 'a SPaT document older than this (s, by its stamp) is stale',
              0.05, 60.0),
    ParamSpec('ego_timeout', 0.5, 'an ego state older than this (s) gives no plan', 0.01, 10.0),
    ParamSpec('signal_group', -1, 'SPaT signal group of the approach (-1: the first group)',
              -1, 1_000_000),
    ParamSpec('conservative', False, 'plan with max_end of red and min_end of green'),
    ParamSpec('stop_dwell', 2.0, 'wait at the line on flashing red / dark (s)', 0.0, 60.0),
    ParamSpec('continuity.enabled', True, 'start each plan on the previous one while the '
              'vehicle follows it (else from the measured state)'),
    ParamSpec('continuity.max_position_error', 1.0, 'measured s further than this from the '
              'previous plan (m) restarts from the measurement', 0.01, 100.0),
    ParamSpec('continuity.max_speed_error', 1.0, 'measured v further than this from the '
              'previous plan (m/s) restarts from the measurement', 0.01, 100.0),
    ParamSpec('green_start_margin', DEFAULT_GREEN_START_MARGIN, 'plan to cross no earlier than this after green '
              'begins (s): keeps a tracking lead from crossing on red', 0.0, 5.0),
    ParamSpec('v_exp', 10.0, 'expected (cruise) speed (m/s)', 0.5, 60.0, read_only=True),
    ParamSpec('v_max', -1.0, 'speed limit (m/s); <= 0 means v_exp + 1', -1.0, 70.0,
              read_only=True),
    ParamSpec('a_min', -2.0, 'deceleration limit (m/s²)', -10.0, -0.1, read_only=True),
    ParamSpec('a_max', 2.0, 'acceleration limit (m/s²)', 0.1, 10.0, read_only=True),
    ParamSpec('j_min', -0.5, 'jerk lower limit (m/s³)', -20.0, -0.01, read_only=True),
    ParamSpec('j_max', 0.5, 'jerk upper limit (m/s³)', 0.01, 20.0, read_only=True),
    ParamSpec('stop_line', 160.0, 'stop line position s (m)', 1.0, 10000.0, read_only=True),
    ParamSpec('exit_s', 190.0, 'end of the test (s of the far side, m)', 1.0, 10000.0,
              read_only=True),
)

LIMIT_KEYS = ('v_exp', 'v_max', 'a_min', 'a_max', 'j_min', 'j_max', 'stop_line', 'exit_s', 'dt')


def _spec_from_plugin(p) -> ParamSpec:
    return ParamSpec(p.name, p.default, p.description, p.min, p.max, read_only=True,
                     choices=p.choices)


class EcoPlannerNode(Node):
    def __init__(self, **kwargs):
        super().__init__('eco_planner_node', **kwargs)
        self.cfg = declare_all(self, NODE_PARAMS)
        name = str(self.cfg['planner'])
        try:
            cls = planner_class(name, self.get_logger())
        except UnknownPlannerError as err:
            raise ParameterError(f'planner: {err}') from None
        plugin_cfg = declare_all(self, [_spec_from_plugin(p) for p in cls.parameters],
                                 prefix=name + '.')
        params = dict(plugin_cfg)
        params.update({k: self.cfg[k] for k in LIMIT_KEYS})
        t0 = time.perf_counter()
        try:
            self.plugin: PlannerPlugin = cls()
            self.plugin.configure(params)
        except ValueError as err:
            raise ParameterError(f'{name}: {err}') from None
        self.get_logger().info(f'planner {name!r} (API v{cls.api_version}) configured in '
                               f'{(time.perf_counter() - t0) * 1e3:.0f} ms')
        self.plugin_name = name
        self._doc: SpatDocument | None = None
        self._spat_invalid = False
        self.spat_rejected = 0
        self._odom: tuple[float, float, float, float] | None = None  # s, v, stamp, received
        self._accel = 0.0
        self._last_plan: Trajectory | None = None
        self.continuity = ContinuityConfig(
            bool(self.cfg['continuity.enabled']),
            float(self.cfg['continuity.max_position_error']),
            float(self.cfg['continuity.max_speed_error']))
        self.cycles = 0
        self.traj_pub = self.create_publisher(JointTrajectory, topics.TRAJECTORY,
                                              topics.qos_for(topics.TRAJECTORY))
        self.status_pub = self.create_publisher(DiagnosticArray, topics.PLANNING_STATUS,
                                                topics.qos_for(topics.PLANNING_STATUS))
        self.create_subscription(String, topics.SPAT, self._on_spat, topics.qos_for(topics.SPAT))
        self.create_subscription(Odometry, topics.ODOM, self._on_odom, topics.qos_for(topics.ODOM))
        self.create_subscription(AccelStamped, topics.ACCEL, self._on_accel,
                                 topics.qos_for(topics.ACCEL))
        self.timer = self.create_timer(float(self.cfg['replan_period']), self.replan)

    # ---- inputs (callbacks only store) ---------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_spat(self, msg: String):
        try:
            doc = decode(msg.data)
            if abs(doc.stop_line - float(self.cfg['stop_line'])) > 0.5:
                self.get_logger().warning(
                    f'SPaT stop_line {doc.stop_line} m differs from the stop_line parameter '
                    f'{self.cfg["stop_line"]} m; planning with the parameter',
                    throttle_duration_sec=10.0)
            self._doc = doc
            self._spat_invalid = False
        except SpatError as err:
            self.spat_rejected += 1
            self._spat_invalid = True
            self.get_logger().warning(f'SPaT rejected ({self.spat_rejected} so far): {err}',
                                      throttle_duration_sec=1.0)

    def _on_odom(self, msg: Odometry):
        self._odom = (msg.pose.pose.position.x, msg.twist.twist.linear.x,
                      to_sec(msg.header.stamp), self._now())

    def _on_accel(self, msg: AccelStamped):
        self._accel = msg.accel.linear.x

    # ---- the cycle ------------------------------------------------------------------------
    def signal_view(self, now: float) -> tuple[SignalView, float | None, str]:
        doc = self._doc
        if doc is None:
            why = 'spat_invalid' if self._spat_invalid else 'no_spat'
            return SignalView.unavailable(), None, why
        age = now - doc.stamp
        group = int(self.cfg['signal_group'])
        group_id = None if group < 0 else group
        stale = self._spat_invalid or age > float(self.cfg['spat_timeout'])
        view = SignalView(doc, group_id, bool(self.cfg['conservative']), stale,
                          float(self.cfg['stop_dwell']), float(self.cfg['green_start_margin']))
        why = 'spat_invalid' if self._spat_invalid else 'spat_stale' if stale else ''
        if not stale and not view.valid:
            why = 'spat_group_missing'
        return view, age, why

    def replan(self):
        now = self._now()
        self.cycles += 1
        view, spat_age, spat_problem = self.signal_view(now)
        spat_age_ms = spat_age * 1e3 if spat_age is not None else None
        odom = self._odom
        if odom is None or now - odom[3] > float(self.cfg['ego_timeout']):
            why = 'no ego state' if odom is None else f'ego state {now - odom[3]:.2f} s old'
            self._publish_status(now, PlannerReport(
                self.plugin_name, 0.0, 'error:stale_ego', False, None, None, '',
                view.revision, spat_age_ms, ERROR, f'no plan: {why}'))
            return
        ego = EgoState(odom[0], odom[1], self._accel, odom[2])
        start = replan_start(ego, self._last_plan, now, self.continuity)
        t0 = time.perf_counter()
        try:
            traj = self.plugin.plan(start.state, view, now)
        except Exception as err:  # a plugin bug must not kill the node: report and go on
            self.get_logger().error(f'planner {self.plugin_name} raised: {err}\n'
                                    + traceback.format_exc(limit=3))
            self._publish_status(now, PlannerReport(
                self.plugin_name, (time.perf_counter() - t0) * 1e3, 'error:planner_exception',
                False, None, None, '', view.revision, spat_age_ms, ERROR, str(err)))
            return
        solve_ms = (time.perf_counter() - t0) * 1e3
        self._last_plan = traj
        self.traj_pub.publish(trajectory_to_msg(traj))
        meta = traj.meta
        fallback = bool(meta.get(META_FALLBACK, False))
        status = str(meta.get(META_STATUS, 'ok'))
        level = OK
        message = status
        if spat_problem:
            level, message = WARN, f'{spat_problem}: planning a stop at the stop line'
            status = f'{status};{spat_problem}'
        if fallback:
            level = WARN
        self._publish_status(now, PlannerReport(
            self.plugin_name, solve_ms, status, fallback, meta.get(META_T_ARRIVAL),
            meta.get(META_V_ARRIVAL), str(meta.get(META_CASE, '')), view.revision,
            spat_age_ms, level, message))

    def _publish_status(self, now: float, report: PlannerReport):
        self.status_pub.publish(report_to_msg(report, now))


def main(args=None):
    return run_node(lambda: EcoPlannerNode(), args)


if __name__ == '__main__':
    raise SystemExit(main())
