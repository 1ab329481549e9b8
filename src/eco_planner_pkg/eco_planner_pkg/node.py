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
  once; nothing of the old timing is kept), if the SPaT trust accepts it: more than one
  publisher on /spat or an inconsistent document stream plans a stop (WARN, the reason in
  the message) until the fault clears (cycle.py, eco_common.spat_trust);
- a document over spat_max_bytes is rejected before it is parsed.

Time: the cycle timer, `now` and every stamp are the node's ROS clock. With
use_sim_time:=true that is /clock, e.g. a recording's time from eco-replay --clock, so the
planner plans once per replan_period of recorded time at any replay rate (eco-replan);
solve_ms stays wall time.
"""
from __future__ import annotations

import gc
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from eco_common.lead import LeadError, msg_to_lead
from eco_common.node_main import run_node
from eco_common.params import ParameterError, declare_all
from eco_common.plan_msg import msg_to_trajectory, trajectory_to_msg
from eco_common.spat_codec import SpatError, decode
from eco_common.time_util import to_sec
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from eco_common import topics
from eco_planner_pkg.cycle import (
    CycleResult,
    CycleSettings,
    PlanCall,
    PlannerCycle,
    configure_plugin,
    deadline_cause,
)
from eco_planner_pkg.parameters import NODE_NAME, NODE_PARAMS
from eco_planner_pkg.plugin_api import api_label
from eco_planner_pkg.registry import UnknownPlannerError, planner_class
from eco_planner_pkg.status import PlannerReport, report_to_msg


class EcoPlannerNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.cfg = declare_all(self, NODE_PARAMS)
        name = str(self.cfg['planner'])
        try:
            cls = planner_class(name, self.get_logger())
        except UnknownPlannerError as err:
            raise ParameterError(f'planner: {err}') from None
        plugin_cfg = declare_all(self, cls.parameters, prefix=name + '.')
        t0 = time.perf_counter()
        try:
            plugin = configure_plugin(cls, self.cfg, plugin_cfg)
        except ValueError as err:
            raise ParameterError(f'{name}: {err}') from None
        self.get_logger().info(f'planner {name!r} ({api_label(cls)}) configured in '
                               f'{(time.perf_counter() - t0) * 1e3:.0f} ms')
        self.plugin_name = name
        self.cycle = PlannerCycle(plugin, name, CycleSettings.from_values(self.cfg))
        self.add_post_set_parameters_callback(self._on_params_set)
        self.traj_pub = self.create_publisher(JointTrajectory, topics.TRAJECTORY,
                                              topics.qos_for(topics.TRAJECTORY))
        self.status_pub = self.create_publisher(DiagnosticArray, topics.PLANNING_STATUS,
                                                topics.qos_for(topics.PLANNING_STATUS))
        self.spat_sub = self.create_subscription(String, topics.SPAT, self._on_spat,
                                                 topics.qos_for(topics.SPAT))
        self.create_subscription(Odometry, topics.ODOM, self._on_odom, topics.qos_for(topics.ODOM))
        self.create_subscription(AccelStamped, topics.ACCEL, self._on_accel,
                                 topics.qos_for(topics.ACCEL))
        self.lead_rejected = 0
        self.create_subscription(JointTrajectory, topics.LEAD, self._on_lead,
                                 topics.qos_for(topics.LEAD))
        self.external_rejected = 0
        if hasattr(plugin, 'offer'):
            # an out-of-process planner (plugins.external): its plans arrive on a topic, and
            # the cycle checks each like any plugin's
            self.external_sub = self.create_subscription(
                JointTrajectory, topics.EXTERNAL_TRAJECTORY, self._on_external_plan,
                topics.qos_for(topics.EXTERNAL_TRAJECTORY))
        self.calls = PluginCalls(self.cycle)
        self.timer = self.create_timer(float(self.cfg['replan_period']), self.replan)
        # Each plan message makes and drops ~5,000 objects, so the collector runs every cycle
        # and a full collection now and then; one started inside a replan traverses every
        # start-up object (rclpy, CasADi, numpy, the plugin's problems) on the replan's time.
        # Frozen, they are skipped (as in the tracker and the bridge).
        gc.collect()
        gc.freeze()

    def close(self):
        self.calls.close()

    @property
    def plugin(self):
        return self.cycle.plugin

    @property
    def spat_rejected(self) -> int:
        return self.cycle.spat_rejected

    @property
    def cycles(self) -> int:
        return self.cycle.cycles

    # ---- inputs (callbacks only store) ---------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_params_set(self, params):
        # declare_all has validated the runtime-settable values; the cycle reads them anew.
        if any(p.name in self.cfg for p in params):
            self.cfg.update({p.name: p.value for p in params if p.name in self.cfg})
            self.cycle.settings = CycleSettings.from_values(self.cfg)

    def _check_spat_publishers(self, now: float) -> None:
        self.cycle.on_spat_publishers(self.spat_sub.get_publisher_count(), now)

    def _on_spat(self, msg: String, info: dict):
        now = self._now()
        self._check_spat_publishers(now)
        try:
            doc = decode(msg.data, self.cycle.settings.spat_max_bytes)
        except SpatError as err:
            self.cycle.on_spat_rejected()
            self.get_logger().warning(
                f'SPaT rejected ({self.cycle.spat_rejected} so far): {err}',
                throttle_duration_sec=1.0)
            return
        if abs(doc.stop_line - float(self.cfg['stop_line'])) > 0.5:
            self.get_logger().warning(
                f'SPaT stop_line {doc.stop_line} m differs from the stop_line parameter '
                f'{self.cfg["stop_line"]} m; planning with the parameter',
                throttle_duration_sec=10.0)
        verdict = self.cycle.on_spat(doc, now, info.get('publication_sequence_number'))
        if not verdict.accepted:
            self.get_logger().warning(
                f'SPaT rejected ({self.cycle.spat_rejected} so far): {verdict.reason}',
                throttle_duration_sec=1.0)

    def _on_external_plan(self, msg: JointTrajectory):
        publishers = self.external_sub.get_publisher_count()
        if publishers > 1:
            # one planner publishes there; a second publisher could be anyone on the domain
            self.cycle.plugin.refuse(f'{publishers} publishers on '
                                     f'{topics.EXTERNAL_TRAJECTORY}: no external plan is used')
            self.get_logger().warning(f'{publishers} publishers on '
                                      f'{topics.EXTERNAL_TRAJECTORY}: external plans refused',
                                      throttle_duration_sec=1.0)
            return
        try:
            plan = msg_to_trajectory(msg, self.plugin_name)
        except (ValueError, IndexError) as err:
            self.external_rejected += 1
            self.get_logger().warning(
                f'external plan rejected ({self.external_rejected} so far): {err}',
                throttle_duration_sec=1.0)
            return
        self.cycle.plugin.offer(plan)

    def _on_odom(self, msg: Odometry):
        self.cycle.on_odom(msg.pose.pose.position.x, msg.twist.twist.linear.x,
                           to_sec(msg.header.stamp), self._now())

    def _on_accel(self, msg: AccelStamped):
        self.cycle.on_accel(msg.accel.linear.x)

    def _on_lead(self, msg: JointTrajectory):
        now = self._now()
        try:
            reason = self.cycle.on_lead(msg_to_lead(msg, 'ros'), now)
        except LeadError as err:
            reason = str(err)
        if reason:  # the last accepted lead ages as if nothing came: lost, it brakes
            self.lead_rejected += 1
            self.get_logger().warning(f'lead rejected ({self.lead_rejected} so far): {reason}',
                                      throttle_duration_sec=5.0)

    # ---- the cycle ------------------------------------------------------------------------
    def signal_view(self, now: float):
        return self.cycle.signal_view(now)

    def replan(self):
        now = self._now()
        self._check_spat_publishers(now)
        call = self.cycle.begin(now)
        result = call if isinstance(call, CycleResult) else self.calls.run(call)
        fault = self.cycle.trust.fault(now)
        if fault:
            self.get_logger().warning(f'SPaT untrusted, planning a stop: {fault}',
                                      throttle_duration_sec=2.0)
        if result.exception:
            self.get_logger().error(f'planner {self.plugin_name} raised: {result.exception}',
                                    throttle_duration_sec=1.0)  # every cause is counted
        if result.plan is not None:
            self.traj_pub.publish(trajectory_to_msg(result.plan))
        self._publish_status(now, result.report)

    def _publish_status(self, now: float, report: PlannerReport):
        self.status_pub.publish(report_to_msg(report, now))


class PluginCalls:
    """The plugin runs in its own thread, so the node's deadline holds whatever the plugin
    does: the timer waits at most plan_deadline_ms for the call, then publishes the bench's
    fallback; while a call is still running, each later cycle publishes the fallback too
    (cause deadline, 'busy'), and the late result is dropped (it was planned from an old
    state). A plugin that never releases the GIL (a long call into C that holds it) still
    stops the whole node: that is the plugin's to fix, or a case for an external planner."""

    def __init__(self, cycle: PlannerCycle):
        self.cycle = cycle
        self._ready = threading.Condition()
        self._job: PlanCall | None = None
        self._done: tuple | None = None
        self._busy_since: float | None = None  # monotonic start of a call not yet returned
        self._closed = False
        self._thread = threading.Thread(target=self._work, name='planner_plugin', daemon=True)
        self._thread.start()

    def run(self, call: PlanCall) -> CycleResult:
        deadline_s = self.cycle.settings.plan_deadline_ms * 1e-3
        with self._ready:
            busy = self._busy_since
            if busy is None:
                # a result left by a call given up on is dropped here (planned from an old
                # state)
                self._job, self._done = call, None
                self._busy_since = time.monotonic()
                self._ready.notify_all()
                finished = self._ready.wait_for(lambda: self._done is not None, deadline_s)
                done, self._done = (self._done, None) if finished else (None, None)
        # the bench's plan is made outside the lock: the worker may return meanwhile
        if busy is not None:
            running_ms = (time.monotonic() - busy) * 1e3
            return self.cycle.give_up(call, deadline_cause(running_ms, busy=True), running_ms)
        if done is None:
            return self.cycle.give_up(call, deadline_cause(deadline_s * 1e3), deadline_s * 1e3)
        return self.cycle.finish(call, *done)

    def _work(self):
        while True:
            with self._ready:
                self._ready.wait_for(lambda: self._job is not None or self._closed)
                if self._closed:
                    return
                call, self._job = self._job, None
            outcome = self.cycle.call_plugin(call)
            with self._ready:
                self._busy_since = None
                self._done = outcome
                self._ready.notify_all()

    def close(self):
        with self._ready:
            self._closed = True
            self._ready.notify_all()


def main(args=None):
    return run_node(lambda: EcoPlannerNode(), args)


if __name__ == '__main__':
    raise SystemExit(main())
