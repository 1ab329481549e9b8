"""dbw_bridge_node: DBW reports on CAN -> /vehicle/odom, /vehicle/accel, /dbw/status; /dbw/enable.

A dedicated thread blocks on the bus and publishes odometry straight from there, so a
VEHICLE_STATE frame reaches DDS without waiting for the executor; the executor only runs
the 10 Hz status timer and the enable service.
"""
from __future__ import annotations

import gc
import sys
import threading
import time

import can
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eco_common.node_main import run_node
from eco_common.params import ParamSpec, declare_all
from eco_common.realtime import ensure_thread_rt_priority
from eco_common.shutdown import uninterrupted
from eco_common.time_util import to_time_msg
from eco_common.trajectory import OdomSample
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import SetBool

from dbw_can_bridge.bridge_core import LEVEL_ERROR, LEVEL_OK, LEVEL_WARN, make_bridge_core
from dbw_can_bridge.codec import AuthKeyError, EncodeError
from dbw_can_bridge.profiles import DEFAULT_PROFILE, UnknownProfileError, load_profile
from dbw_can_bridge.protocol import SYSTEM_CMD_PERIOD_S, EcuState, Reason, Request
from dbw_can_bridge.transport import (
    SUPPORTED_INTERFACES,
    TransportError,
    open_bus,
    resolve_transport,
)
from eco_common import topics

NODE_NAME = 'dbw_bridge'
PARAMS = (
    ParamSpec('dbw_profile', DEFAULT_PROFILE, 'DBW profile: the CAN interface of the vehicle '
              '(entry-point group eco_bench.dbw_profiles: eco_dbw, pacmod3, ...)', read_only=True),
    ParamSpec('start_position_m', -10.0, 'position s where the vehicle is when by-wire control '
              'is first enabled, for profiles that report no position (pacmod3), m',
              min=-1e6, max=1e6, read_only=True),
    ParamSpec('can_interface', '', 'CAN interface; empty: ECO_CAN_INTERFACE, else socketcan on '
              'vcan0 where it exists, else udp_multicast', read_only=True,
              choices=('', *SUPPORTED_INTERFACES)),
    ParamSpec('can_channel', '', 'CAN channel; empty: ECO_CAN_CHANNEL, else the interface '
              'default (vcan0, 239.74.163.2)', read_only=True),
    ParamSpec('distance_offset_m', 0.0, 'added to the ECU distance for pose.position.x, m',
              min=-1e6, max=1e6),
    ParamSpec('frame_id', topics.APPROACH_FRAME, 'header.frame_id of /vehicle/odom and accel'),
    ParamSpec('child_frame_id', 'base_link', 'child_frame_id of /vehicle/odom'),
    ParamSpec('status_rate_hz', 10.0, '/dbw/status publication rate, Hz', min=0.5, max=100.0,
              read_only=True),
    ParamSpec('vehicle_state_timeout_s', 0.0, 'the speed report (eco_dbw VEHICLE_STATE, 10 ms) '
              'older than this is a report timeout (ERROR); 0: 5 periods of the profile',
              min=0.0, max=10.0),
    ParamSpec('system_report_timeout_s', 0.0, 'the status report (eco_dbw SYSTEM_RPT, 100 ms) '
              'older than this is a report timeout (ERROR); 0: 5 periods of the profile',
              min=0.0, max=10.0),
    ParamSpec('rx_rt_priority', 11, 'SCHED_RR priority of the node\'s Python threads (the '
              'CAN receive thread on the odometry path, the executor and its workers), kept '
              'where the process already runs higher; without the privilege a log line and '
              'the inherited scheduling; 0: inherit', min=0, max=49, read_only=True),
    ParamSpec('enable_timeout_s', 1.0, '/dbw/enable waits at most this long for the ECU, s',
              min=0.1, max=10.0),
    ParamSpec('auth_key_file', '', "shared key file of authenticated commands (eco_dbw MAC, "
              "the ECU's and the tracker's auth_key_file): /dbw/enable signs its SYSTEM_CMD "
              "and only authentic SYSTEM_CMD frames set the counter it continues; '': off",
              read_only=True),
)

_LEVELS = {LEVEL_OK: DiagnosticStatus.OK, LEVEL_WARN: DiagnosticStatus.WARN,
           LEVEL_ERROR: DiagnosticStatus.ERROR}


class DbwBridgeNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        self.params = declare_all(self, PARAMS)
        self.transport = resolve_transport(self.params['can_interface'],
                                           self.params['can_channel'])
        self.profile = load_profile(self.params['dbw_profile'])
        self.core = make_bridge_core(self.params, self.profile)
        self.codec = self.core.codec
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._system_counter = self.codec.new_counter('SYSTEM_CMD') \
            if 'SYSTEM_CMD' in self.codec.frame_names else None
        self.bus = open_bus(self.transport)
        self.odom_pub = self.create_publisher(Odometry, topics.ODOM, topics.qos_for(topics.ODOM))
        self.accel_pub = self.create_publisher(AccelStamped, topics.ACCEL,
                                               topics.qos_for(topics.ACCEL))
        self.status_pub = self.create_publisher(DiagnosticArray, topics.DBW_STATUS,
                                                topics.qos_for(topics.DBW_STATUS))
        # runs only after declare_all's validation accepted the change
        self.add_post_set_parameters_callback(self._on_params_set)
        # The service waits for the ECU; its own group keeps the status timer running.
        self.create_service(SetBool, topics.DBW_ENABLE_SERVICE, self._on_enable,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_timer(1.0 / self.params['status_rate_hz'], self._publish_status)
        self._running = True
        # /vehicle/odom stalled for 334 ms while CAN frames kept arriving: under normal
        # scheduling the receive thread waited on the CPU run queue for up to ~480 ms on a
        # loaded host; at eco-run's SCHED_RR 10 it still waited for the GIL while a thread
        # holding it was preempted by other processes' work at that level. Set here, in the
        # thread that will spin, it is inherited by the receive thread and the executor's
        # workers, which start later; the middleware's threads (already running, never
        # holding the GIL) keep theirs.
        self.scheduling = ensure_thread_rt_priority(int(self.params['rx_rt_priority']))
        self._rx_thread = threading.Thread(target=self._receive_loop, name='dbw_can_rx',
                                           daemon=True)
        self._rx_thread.start()
        # The same stall: one GIL hand-off in 1 ms rather than 5 ms, and the
        # start-up objects (rclpy, cantools) out of the full collections, which took
        # 60-67 ms here under load when they traversed them.
        sys.setswitchinterval(0.001)
        gc.collect()
        gc.freeze()
        self.get_logger().info(f'bridging {self.profile.name} DBW reports from '
                               f'{self.transport.describe()}')

    def _on_params_set(self, params) -> None:
        for param in params:
            with self._lock:
                if param.name == 'distance_offset_m':
                    self.core.distance_offset_m = float(param.value)
                elif param.name == 'vehicle_state_timeout_s':
                    self.core.vehicle_state_timeout_s = float(param.value) \
                        or self.profile.motion_timeout_s()
                elif param.name == 'system_report_timeout_s':
                    self.core.system_report_timeout_s = float(param.value) \
                        or self.profile.status_timeout_s()
            if param.name in self.params:
                self.params[param.name] = param.value

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ----------------------------------------------------------- CAN thread
    def _receive_loop(self) -> None:
        self.get_logger().info(f'CAN receive thread and executor: {self.scheduling}')
        while self._running:
            try:
                msg = self.bus.recv(timeout=0.1)
            except (can.CanError, OSError) as err:
                if self._running:
                    self.get_logger().error(f'CAN receive failed: {err}',
                                            throttle_duration_sec=5.0)
                    time.sleep(0.1)
                continue
            if msg is None:
                continue
            now = self._now()
            with self._changed:
                sample = self.core.on_frame(msg, now)
                self._changed.notify_all()
            if sample is not None:
                try:
                    self._publish_odom(sample)
                except RuntimeError:  # rclpy's RCLError
                    if self.context.ok():
                        raise
                    return  # Ctrl-C: rclpy invalidated the publishers before close()

    def _publish_odom(self, sample: OdomSample) -> None:
        stamp = to_time_msg(sample.t)
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = self.params['frame_id']
        odom.child_frame_id = self.params['child_frame_id']
        odom.pose.pose.position.x = sample.s
        odom.pose.pose.orientation.w = 1.0
        odom.twist.twist.linear.x = sample.v
        self.odom_pub.publish(odom)
        accel = AccelStamped()
        accel.header.stamp = stamp
        accel.header.frame_id = self.params['frame_id']
        accel.accel.linear.x = sample.a
        self.accel_pub.publish(accel)

    # -------------------------------------------------------------- status
    def _publish_status(self) -> None:
        now = self._now()
        with self._lock:
            status = self.core.status(now)
        msg = DiagnosticArray()
        msg.header.stamp = to_time_msg(now)
        entry = DiagnosticStatus(name='dbw', hardware_id=f'dbw_ecu@{self.transport.describe()}',
                                 level=_LEVELS[status.level], message=status.message)
        entry.values = [KeyValue(key=k, value=v) for k, v in status.values.items()]
        msg.status = [entry]
        self.status_pub.publish(msg)

    # ------------------------------------------------------------- enable
    def _send_system(self, request: Request) -> None:
        with self._lock:
            seen = self.core.last_system_cmd_counter
        if seen is not None:
            # another sender (the tracker) uses SYSTEM_CMD too: continue its sequence
            self._system_counter.continue_after(seen)
        # the frame and the record of its counter are one step (as the tracker's commands)
        with uninterrupted():
            counter = self._system_counter.next()
            try:
                msg = self.codec.encode('SYSTEM_CMD', {'REQUEST': int(request)}, counter)
                self.bus.send(msg)
            except (can.CanError, EncodeError) as err:
                raise RuntimeError(f'cannot send SYSTEM_CMD: {err}') from err
            with self._lock:
                self.core.last_system_cmd_counter = counter

    def _on_enable(self, request, response):
        want = bool(request.data)
        try:
            response.success, response.message = self._handshake(want)
        except RuntimeError as err:
            response.success, response.message = False, str(err)
        # rclpy binds a severity to each call site: one call per level
        if response.success:
            self.get_logger().info(f'/dbw/enable {want}: {response.message}')
        else:
            self.get_logger().warning(f'/dbw/enable {want}: {response.message}')
        return response

    def _handshake(self, enable: bool) -> tuple[bool, str]:
        """Send the request (repeated each SYSTEM_CMD period) until the ECU confirms."""
        deadline = time.monotonic() + self.params['enable_timeout_s']
        if self._system_counter is None:
            return False, (f'refused: DBW profile {self.profile.name} has no system request '
                           'frame; the tracker enables it through its command frames '
                           '(auto_enable)')
        # No early refusal from the reports: they state the command in force (0 until
        # enabled), not the last one asked; the ECU's ENABLE_REJECTED names its rule.
        request = Request.ENABLE if enable else Request.DISABLE
        while True:
            sent_at = self._now()
            self._send_system(request)
            resend_at = min(deadline, time.monotonic() + SYSTEM_CMD_PERIOD_S * 1.5)
            with self._changed:
                while time.monotonic() < resend_at:
                    rpt = self.core.system_report()
                    status = self.core.ecu_status()
                    if rpt.t >= sent_at and status is not None:
                        state, reason = status.state, status.reason
                        if enable and state is EcuState.ACTIVE:
                            return True, 'ECU ACTIVE'
                        if not enable and state is not EcuState.ACTIVE:
                            return True, f'ECU {state.name}'
                        if enable and reason == Reason.ENABLE_REJECTED:
                            return False, (
                                f'ECU refused the enable in state {state.name}: it needs READY '
                                '(THROTTLE_CMD/BRAKE_CMD with ENABLE=0 flowing), zero pedal, no '
                                'fault and no override')
                    self._changed.wait(timeout=max(0.0, resend_at - time.monotonic()))
            if time.monotonic() >= deadline:
                state = self.core.ecu_state()
                return False, (f'no confirmation within {self.params["enable_timeout_s"]} s '
                               f'(last ECU state {state.name if state is not None else "unknown"})')

    def close(self) -> None:
        self._running = False
        if self._rx_thread.is_alive():
            self._rx_thread.join(timeout=1.0)
        self.bus.shutdown()


class _ExecutorAfterInit:
    """Builds the MultiThreadedExecutor only once rclpy is initialised (run_node inits)."""

    def __init__(self):
        self._executor = None

    def add_node(self, node) -> None:
        self._executor = MultiThreadedExecutor(num_threads=2)
        self._executor.add_node(node)

    @property
    def context(self):
        return self._executor.context

    def spin_once(self, timeout_sec: float | None = None) -> None:
        self._executor.spin_once(timeout_sec=timeout_sec)


def _make_node():
    try:
        return DbwBridgeNode()
    except (TransportError, UnknownProfileError) as err:
        from eco_common.params import ParameterError
        raise ParameterError(str(err)) from err
    except AuthKeyError as err:
        from eco_common.params import ParameterError
        raise ParameterError(f'invalid parameters: auth_key_file: {err}') from err


def main(args=None) -> int:
    return run_node(_make_node, args, executor=_ExecutorAfterInit())


if __name__ == '__main__':
    import sys
    sys.exit(main())

