"""eco_tracker_node: the thin ROS shell around TrackerCore, talking python-can to the ECU.

Threads: the rclpy executor runs the subscriptions and the control timer; a python-can
Notifier thread decodes the ECU's reports (and, with state_source 'can', the vehicle
state). Every control step runs under one lock, from whichever thread triggers it.

/control/status goes out through eco_common.detached_publisher: rclpy's publish holds
the GIL while the middleware makes it wait, and every thread here, the CAN commands
included, would wait with it (such waits reach ~330 ms here: `tools/bench-control-gaps`
prints each run's status_publish_max_ms).

Command timing is eco_control_pkg.schedule.CommandSchedule (shared with the lockstep
simulator): a step right after each fresh vehicle state, the timer filling gaps.
"""
from __future__ import annotations

import gc
import sys
import threading
import time

import can
from dbw_can_bridge.codec import AuthKeyError, CounterCheck, Decoded
from dbw_can_bridge.transport import TransportError, open_bus, resolve_transport
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eco_common.detached_publisher import DetachedPublisher
from eco_common.lead import LeadError, msg_to_lead
from eco_common.node_main import run_node
from eco_common.params import ParameterError, declare_all
from eco_common.plan_msg import msg_to_trajectory
from eco_common.shutdown import uninterrupted
from eco_common.spat_codec import SpatError
from eco_common.spat_codec import decode as decode_spat
from eco_common.time_util import to_sec, to_time_msg
from eco_common.trajectory import EgoState
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from eco_common import topics
from eco_control_pkg.controller import ControlOutput, Mode
from eco_control_pkg.envelope import COUNT_KEYS
from eco_control_pkg.parameters import (
    NODE_NAME,
    SPECS,
    controller_config,
    make_tracker_core,
    profile_values,
)
from eco_control_pkg.schedule import CommandSchedule, ScheduleConfig
from eco_control_pkg.tracker import CanStateEstimate

STATUS_KEYS = ('mode', 's_ref', 'v_ref', 'a_ref', 's', 'v', 'e_s', 'e_v', 'a_cmd',
               'throttle_pct', 'brake_decel', 'plan_age_ms', 'state_age_ms', 'odom_stamp',
               'error', 'ecu', 'trigger', 'send_errors', 'max_command_gap_ms', 'rejected_inputs',
               'spat_trust', 'envelope', *COUNT_KEYS, 'lead', 'gap', 'lead_rejected',
               'status_publish_max_ms', 'status_dropped')
_LIVE_PARAMS = frozenset(s.name for s in SPECS if not s.read_only)


class EcoTrackerNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        # The control path shares the interpreter with plan conversion and CAN decoding:
        # a short switch interval bounds how long it waits for the GIL (default 5 ms).
        sys.setswitchinterval(0.001)
        # control_rate_hz is capped at the DBW profile's command rate (parameters.profile_values)
        try:
            self.values = profile_values(declare_all(self, SPECS))
        except LookupError as err:  # an unknown dbw_profile: the message lists the known ones
            raise ParameterError(f'invalid parameters: dbw_profile: {err}') from err
        v = self.values
        if len(v['grade_profile_s']) != len(v['grade_profile_pct']):
            raise ParameterError('invalid parameters: grade_profile_s and grade_profile_pct '
                                 'must have the same length')
        self.period = 1.0 / v['control_rate_hz']
        try:
            self.core = make_tracker_core(v)
        except AuthKeyError as err:
            raise ParameterError(f'invalid parameters: auth_key_file: {err}') from err
        except (OSError, ValueError) as err:
            raise ParameterError(f'invalid parameters: pedal map: {err}') from err
        self.codec = self.core.frames.codec
        self.profile = self.core.frames.profile
        self.schedule = CommandSchedule(ScheduleConfig.from_values(v))
        try:
            self.transport = resolve_transport(v['can_interface'], v['can_channel'])
            self.bus = open_bus(self.transport)
        except TransportError as err:
            raise ParameterError(f'invalid parameters: CAN: {err}') from err

        self._lock = threading.Lock()
        self._closed = False
        self._failure = ''
        self._last_step_mono = -1.0
        self._odom_stamp = float('nan')
        self._accel = 0.0
        self._estimate = CanStateEstimate(self.profile)
        self._report_check = CounterCheck(resync_after_s=0.5)
        self.send_errors = 0
        self.max_command_gap_s = 0.0
        self.rejected_inputs = 0
        self._status_msg, self._kv = self._make_status_msg()

        self.status_pub = DetachedPublisher(self.create_publisher(
            DiagnosticArray, topics.CONTROL_STATUS, topics.qos_for(topics.CONTROL_STATUS)))
        self._raw_plan: bytes | None = None
        self._plan_ready = threading.Condition()
        self._plan_thread = threading.Thread(target=self._plan_worker, name='plan_conversion',
                                             daemon=True)
        self._plan_thread.start()
        self.create_subscription(JointTrajectory, topics.TRAJECTORY, self._on_trajectory_raw,
                                 topics.qos_for(topics.TRAJECTORY), raw=True)
        self.spat_sub = self.create_subscription(String, topics.SPAT, self._on_spat,
                                                 topics.qos_for(topics.SPAT))
        self.lead_rejected = 0
        self.create_subscription(JointTrajectory, topics.LEAD, self._on_lead,
                                 topics.qos_for(topics.LEAD))
        self._state_from_can = v['state_source'] == 'can'
        if not self._state_from_can:
            self.create_subscription(Odometry, topics.ODOM, self._on_odom,
                                     topics.qos_for(topics.ODOM))
            self.create_subscription(AccelStamped, topics.ACCEL, self._on_accel,
                                     topics.qos_for(topics.ACCEL))
        self.add_post_set_parameters_callback(self._on_params_set)
        # Only what the tracker reads wakes the receive thread (kernel filters on SocketCAN).
        wanted = [self.codec.frame_id(name) for name in self.profile.report_frames
                  if self._state_from_can or name not in self._estimate.frames]
        if 'SYSTEM_CMD' in self.codec.frame_names:  # shared with the bridge's /dbw/enable
            wanted.append(self.codec.frame_id('SYSTEM_CMD'))
        self.bus.set_filters([{'can_id': i, 'can_mask': 0x7FF, 'extended': False}
                              for i in wanted])
        self.notifier = can.Notifier(self.bus, [self._on_can], timeout=0.1)
        # The command cadence is wall time whatever use_sim_time says: the ECU drops out
        # after 100 ms without a command. Plans and states are read on the ROS clock.
        self.timer = self.create_timer(self.period, self._on_timer,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))
        # Each plan message makes and drops ~10^5 objects, so full collections run every few
        # seconds; traversing every start-up object (rclpy, cantools, numpy) made them take
        # ~50 ms, longer under load: frozen, they are skipped and the pauses stay short.
        gc.collect()
        gc.freeze()
        self.get_logger().info(
            f'tracking on {self.transport.describe()} at {v["control_rate_hz"]:.0f} Hz, '
            f'state from {v["state_source"]}, pedal map {v["pedal_map"]}')

    # -- inputs --------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_trajectory_raw(self, data: bytes):
        # Only the bytes are taken here: building a 350-point JointTrajectory in Python
        # costs ~15 ms, which would delay the odometry callbacks and so every command.
        with self._plan_ready:
            self._raw_plan = data  # the newest plan wins; an unconverted older one is dropped
            self._plan_ready.notify()

    def _plan_worker(self):
        while True:
            with self._plan_ready:
                while self._raw_plan is None and not self._closed:
                    self._plan_ready.wait()
                if self._closed:
                    return
                data, self._raw_plan = self._raw_plan, None
            try:
                plan = msg_to_trajectory(deserialize_message(data, JointTrajectory))
            except Exception as err:  # noqa: BLE001 - a malformed plan must not kill the worker
                self.rejected_inputs += 1
                self.get_logger().warning(f'plan rejected: {err}', throttle_duration_sec=5.0)
                continue
            with self._lock:
                self.core.on_plan(plan)

    def _on_spat(self, msg: String, info: dict):
        now = self._now()
        publishers = self.spat_sub.get_publisher_count()
        try:
            doc = decode_spat(msg.data, self.values['spat_max_bytes'])
        except SpatError as err:
            doc, reason = None, str(err)
        with self._lock:
            self.core.on_spat_publishers(publishers, now)
            if doc is not None:
                verdict = self.core.on_spat(doc, now, info.get('publication_sequence_number'))
                reason = verdict.reason
        if reason:
            self.rejected_inputs += 1
            self.get_logger().warning(f'SPaT rejected: {reason}', throttle_duration_sec=5.0)

    def _on_lead(self, msg: JointTrajectory):
        now = self._now()
        try:
            lead, reason = msg_to_lead(msg, 'ros'), ''
        except LeadError as err:
            lead, reason = None, str(err)
        if not reason:
            with self._lock:
                reason = self.core.on_lead(lead, now)
        if reason:  # the last accepted lead ages as if nothing came: lost, it brakes
            self.rejected_inputs += 1
            self.lead_rejected += 1
            self.get_logger().warning(f'lead rejected: {reason}', throttle_duration_sec=5.0)

    def _on_accel(self, msg: AccelStamped):
        self._accel = msg.accel.linear.x

    def _on_odom(self, msg: Odometry):
        stamp = to_sec(msg.header.stamp)
        state = EgoState(s=msg.pose.pose.position.x, v=msg.twist.twist.linear.x,
                         a=self._accel, stamp=stamp)
        with self._lock:
            self.core.on_state(state)
            self._odom_stamp = stamp
        self._state_arrived('state')

    def _on_can(self, msg: can.Message):
        if self.core.frames.is_own_echo(msg):
            return
        now = self._now()
        frame = self.codec.decode(msg, self._report_check, now)
        if not isinstance(frame, Decoded):
            return
        fresh_state = None
        with self._lock:
            if self._state_from_can:  # the estimate reads every report (pacmod3: enable)
                fresh_state = self._estimate.on_frame(frame, now)
                if fresh_state is not None:
                    self.core.on_state(fresh_state)
                    self._odom_stamp = fresh_state.stamp
            if frame.name not in self._estimate.frames:
                self.core.on_report(frame, now)
        if fresh_state is not None:
            self._state_arrived('can_state')

    def _state_arrived(self, trigger: str):
        mono = time.monotonic()
        if self.schedule.on_state(mono):
            self._step(trigger)

    def _on_timer(self):
        if self.schedule.on_timer(time.monotonic()):
            self._step('timer')

    def _on_params_set(self, params):
        changed = {p.name: p.value for p in params if p.name in _LIVE_PARAMS}
        if not changed:
            return
        with self._lock:
            self.values.update(changed)
            self.core.controller.reconfigure(controller_config(self.values))
            self.schedule.config = ScheduleConfig.from_values(self.values)

    # -- control step --------------------------------------------------------------------

    def _step(self, trigger: str):
        with self._lock:
            if self._closed:
                return
            mono = time.monotonic()
            late = 0.0
            if self._last_step_mono > 0:
                gap = mono - self._last_step_mono
                self.max_command_gap_s = max(self.max_command_gap_s, gap)
                if gap > 4 * self.period:  # the ECU disengages after 100 ms without commands
                    late = gap
            self._last_step_mono = mono
            self.schedule.stepped(mono)
            now = self._now()
            if self._failure:
                out = ControlOutput(Mode.FAULT, 0.0, 0.0, 0.0, error=self._failure)
                self._send(self.core.shutdown_frames())
            else:
                try:
                    result = self.core.tick(now)
                except Exception as err:  # a bug must not leave the ECU with a live command
                    self._failure = f'tracker failure: {type(err).__name__}: {err}'
                    self.get_logger().error(self._failure)
                    self._send(self.core.shutdown_frames())
                    return
                self._send(result.frames)
                out = result.output
            self._publish_status(now, out, trigger)
            if late:  # logged after the overdue command is out: a log line is a publish too
                self.get_logger().warning(
                    f'control step {late * 1e3:.0f} ms after the previous one '
                    f'(trigger {trigger}); the process was not scheduled',
                    throttle_duration_sec=1.0)

    def _send(self, frames):
        gap = self.profile.frame_separation_s  # pacmod3: 500 us between frames
        for i, msg in enumerate(frames):
            if gap and i:
                time.sleep(gap)
            # a Ctrl-C between the send and the commit would make the shutdown frames
            # repeat this frame's counter (eco_common.shutdown.uninterrupted)
            with uninterrupted():
                try:
                    self.bus.send(msg)
                except can.CanError:
                    self.send_errors += 1  # the counter is not consumed: the next frame reuses it
                    continue
                self.core.frames.commit(msg)

    def _make_status_msg(self):
        status = DiagnosticStatus(name='tracker', hardware_id='eco_tracker')
        kv = {key: KeyValue(key=key, value='') for key in STATUS_KEYS}
        status.values = list(kv.values())
        return DiagnosticArray(status=[status]), kv

    def _publish_status(self, now: float, out: ControlOutput, trigger: str):
        msg, kv = self._status_msg, self._kv
        msg.header.stamp = to_time_msg(now)
        status = msg.status[0]
        error = out.error
        status.level = DiagnosticStatus.ERROR if error or out.mode is Mode.FAULT else (
            DiagnosticStatus.WARN if out.mode in (Mode.WAIT_ECU, Mode.ENGAGING)
            else DiagnosticStatus.OK)
        status.message = error or out.mode.value
        kv['mode'].value = out.mode.value
        for key in ('s_ref', 'v_ref', 'a_ref', 's', 'v', 'e_s', 'e_v', 'a_cmd', 'throttle_pct',
                    'brake_decel'):
            kv[key].value = f'{getattr(out, key):.4f}'
        kv['plan_age_ms'].value = f'{out.plan_age_s * 1e3:.1f}'
        kv['state_age_ms'].value = f'{out.state_age_s * 1e3:.2f}'
        kv['odom_stamp'].value = f'{self._odom_stamp:.9f}'
        kv['error'].value = error
        hs = self.core.handshake
        kv['ecu'].value = hs.ecu_state.name if hs.ecu_state is not None else 'UNKNOWN'
        kv['trigger'].value = trigger
        kv['send_errors'].value = str(self.send_errors)
        kv['max_command_gap_ms'].value = f'{self.max_command_gap_s * 1e3:.1f}'
        kv['rejected_inputs'].value = str(self.rejected_inputs)
        kv['spat_trust'].value = self.core.spat_trust.fault(now) or 'ok'
        kv['envelope'].value = out.envelope
        for key, count in self.core.controller.envelope_counts.items():
            kv[key].value = str(count)
        kv['lead'].value = self.core.lead.status
        kv['gap'].value = f'{out.gap:.3f}'
        kv['lead_rejected'].value = str(self.lead_rejected)
        kv['status_publish_max_ms'].value = f'{self.status_pub.longest_call_s * 1e3:.1f}'
        kv['status_dropped'].value = str(self.status_pub.dropped)
        self.status_pub.publish(msg)

    # -- shutdown ------------------------------------------------------------------------

    def close(self):
        """Neutral pedals and SYSTEM_CMD disable, then release the bus (run_node calls it)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._send(self.core.shutdown_frames())
        with self._plan_ready:
            self._plan_ready.notify()
        self.timer.cancel()
        self.notifier.stop()
        self.bus.shutdown()
        if not self.status_pub.close():  # before destroy_node: the thread uses the publisher
            self.get_logger().warning('/control/status still blocked in the middleware at '
                                      'shutdown; its last samples may be lost')


def main(args=None) -> int:
    return run_node(EcoTrackerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

