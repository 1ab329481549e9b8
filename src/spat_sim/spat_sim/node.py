"""spat_sim_node: publishes eco_spat/1 on /spat (std_msgs/String), degraded as configured.

Thin: parameters -> pure cores (SpatGenerator, V2xChannel); /vehicle/odom -> OdomSample;
a timer at publish_period_s generates a document, the channel decides if and when it is
published. All times are ROS time (use_sim_time works).
"""
from __future__ import annotations

import faulthandler
import sys

import rclpy
from eco_common.lead import lead_to_msg
from eco_common.node_main import run_node
from eco_common.params import ParameterError, ParamSpec, declare_all
from eco_common.time_util import to_sec
from eco_common.topics import LEAD, ODOM, SPAT, SPAT_TRUTH, qos_for
from eco_common.trajectory import OdomSample
from nav_msgs.msg import Odometry
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from v2x_bridge.j2735 import asn1_files_problem
from v2x_bridge.rsu import V2X_TRANSPORTS, RsuConfig, RsuEmulator

from eco_common import signal_truth
from eco_common import spat_codec as codec
from spat_sim.actuation import (
    DEFAULT_TRIGGER_DISTANCE_M,
    DEFAULT_TRIGGER_TIME_S,
    TRIGGER_MODES,
)
from spat_sim.factory import (
    CONFIG_ERRORS,
    LEAD_SCRIPT_FIELDS,
    LEAD_SOURCES,
    SIGNAL_SOURCES,
    channel_config,
    make_spat_core,
    sumo_flat,
)
from spat_sim.generator import ANCHOR_MODES
from spat_sim.lead_script import PLACEMENTS, LeadScriptConfig
from spat_sim.signal_plan import (
    REFERENCE_GREEN_S,
    REFERENCE_RED_S,
    REFERENCE_STOP_LINE,
    REFERENCE_YELLOW_S,
)
from spat_sim.sumo.intersection import DEFAULT_WARMUP_S, SumoFault
from spat_sim.sumo.intersection import FAULTS as SUMO_FAULTS
from spat_sim.sumo.scenario import SumoScenario

NODE_NAME = 'spat_sim_node'
SUMO_FAULT_EXIT = 4  # SUMO stopped mid-run (a hung one: faulthandler's exit code, 1)
RUNTIME = ('stale', 'loss_probability', 'latency_s', 'latency_jitter_s', 'likely_end_noise_s')
BIG_TIME = 1e12  # ROS seconds; far beyond any wall-clock epoch this bench will see
_SUMO_FLAT = sumo_flat(SumoScenario(), DEFAULT_WARMUP_S)
_LEAD = LeadScriptConfig()
_RSU = RsuConfig()

PARAMS = (
    ParamSpec('source', 'plan', 'plan: the fixed-time plan and red extension below; sumo: '
              "SUMO's actuated intersection with traffic (the sumo_* parameters)",
              read_only=True, choices=SIGNAL_SOURCES),
    # The plan (replaced by plan_file when that is set).
    ParamSpec('red_s', REFERENCE_RED_S, 'red duration (s)', 0.1, 3600.0, read_only=True),
    ParamSpec('yellow_s', REFERENCE_YELLOW_S, 'yellow duration (s)', 0.1, 3600.0,
              read_only=True),
    ParamSpec('green_s', REFERENCE_GREEN_S, 'green duration (s)', 0.1, 3600.0, read_only=True),
    ParamSpec('red_offset', 0.0, 'red begins this long after the anchor (s)', -3600.0, 3600.0,
              read_only=True),
    ParamSpec('stop_line', REFERENCE_STOP_LINE, 'stop line position s (m)', 0.0, 100000.0,
              read_only=True),
    ParamSpec('intersection_id', 1, 'intersection id in the document', 0, 2 ** 31 - 1,
              read_only=True),
    ParamSpec('group_id', 1, 'signal group id of the approach', 0, 2 ** 31 - 1, read_only=True),
    ParamSpec('plan_file', '', 'YAML signal plan (eco_signal_plan/1); empty: use the '
              'plan parameters above', read_only=True),
    # Anchoring.
    ParamSpec('anchor', 'vehicle_entry', 'vehicle_entry: cycle anchored at t0 (s = 0 '
              'crossing on /vehicle/odom); absolute: anchored at cycle_start',
              read_only=True, choices=ANCHOR_MODES),
    ParamSpec('cycle_start', 0.0, "ROS time (s) of the anchor when anchor is 'absolute'",
              -BIG_TIME, BIG_TIME, read_only=True),
    ParamSpec('anchor_tolerance_s', 0.001, 'a measured t0 within this of the provisional '
              'anchor keeps the plan (and revision)', 0.0, 1.0, read_only=True),
    ParamSpec('provisional_anchor_tolerance_s', 0.05, 'the predicted t0 must move by more '
              'than this to change the provisional plan', 0.0, 10.0, read_only=True),
    ParamSpec('horizon_cycles', 2, 'cycles covered after stamp', 2, 20, read_only=True),
    # Actuated red extension.
    ParamSpec('trigger_mode', 'distance', 'distance: vehicle reaches stop_line - '
              'trigger_distance_m; time: at anchor + trigger_time_s; none',
              read_only=True, choices=TRIGGER_MODES),
    ParamSpec('trigger_distance_m', DEFAULT_TRIGGER_DISTANCE_M,
              'distance before the stop line that triggers the extension (m)',
              0.0, 100000.0, read_only=True),
    ParamSpec('trigger_time_s', DEFAULT_TRIGGER_TIME_S,
              'time after the anchor that triggers the extension (s)', 0.0, 1e6,
              read_only=True),
    ParamSpec('red_extension_s', 0.0, 'red extension when triggered (s); reference 0/2/4/6',
              0.0, 30.0, read_only=True),
    ParamSpec('max_extension_s', 6.0, 'actuated upper bound carried in red max_end (s)',
              0.0, 30.0, read_only=True),
    ParamSpec('extension_repeat', False, 'fire once per cycle (time) or per approach pass '
              '(distance) instead of once per test', read_only=True),
    # V2X degradation.
    ParamSpec('publish_period_s', 0.1, 'period of SPaT generation (s); 0.1 = 10 Hz',
              0.005, 10.0, read_only=True),
    ParamSpec('latency_s', 0.0, 'added delivery latency (s); stamp keeps generation time',
              0.0, 10.0),
    ParamSpec('latency_jitter_s', 0.0, 'extra uniform [0, jitter] latency per message (s)',
              0.0, 10.0),
    ParamSpec('loss_probability', 0.0, 'probability that a publication is dropped', 0.0, 1.0),
    ParamSpec('likely_end_noise_s', 0.0, 'std dev of noise on future likely_end (s), '
              'clipped to [min_end, max_end]', 0.0, 60.0),
    ParamSpec('stale_after_s', 0.0, 'stop publishing this long after start (s); 0 = never',
              0.0, 1e6, read_only=True),
    ParamSpec('stale', False, 'runtime switch: true stops publishing (stale SPaT)'),
    # The RSU emulator (v2x_bridge.rsu): the delivered documents go out as standard messages
    # over UDP to a v2x_bridge_node, which publishes /spat; this node then publishes none.
    ParamSpec('v2x_transport', 'ros', 'ros: publish /spat; etsi_spatem: send each delivered '
              'document as an ETSI SPATEM datagram to rsu_address:rsu_port; j2735: as a SAE '
              'J2735 MessageFrame, encoded with rsu_j2735_asn1', read_only=True,
              choices=V2X_TRANSPORTS),
    ParamSpec('rsu_j2735_asn1', [''], 'v2x_transport j2735: the J2735 ASN.1 files (SAE '
              'licenses them; the bench cannot ship them)', read_only=True,
              check=asn1_files_problem),
    ParamSpec('rsu_address', _RSU.address, 'where the RSU emulator sends (the bridge)',
              read_only=True),
    ParamSpec('rsu_port', _RSU.port, "the bridge's UDP port", 1, 65535, read_only=True),
    ParamSpec('rsu_station_id', _RSU.station_id, "the emulated RSU's ITS station id", 0,
              2 ** 32 - 1, read_only=True),
    ParamSpec('rsu_clock_offset_s', _RSU.clock_offset_s, "the RSU's clock reads this much "
              "less than the bench's: a receiver clock that is off, for the bridge to measure",
              -60.0, 60.0, read_only=True),
    ParamSpec('seed', 0, "seed of the degradation random streams and of SUMO's traffic",
              0, 2 ** 31 - 1, read_only=True),
    # source: sumo (spat_sim.sumo.scenario has the meaning of each)
    ParamSpec('sumo_demand', _SUMO_FLAT['sumo_demand'], 'veh/h per movement, MOVEMENT=veh/h '
              '(FROM-TO of the arms N/E/S/W)', read_only=True),
    ParamSpec('sumo_major_lanes', _SUMO_FLAT['sumo_major_lanes'], 'lanes of the major road '
              'each way', 1, 4, read_only=True),
    ParamSpec('sumo_major_speed', _SUMO_FLAT['sumo_major_speed'], 'major road speed limit '
              '(m/s)', 1.0, 40.0, read_only=True),
    ParamSpec('sumo_minor_speed', _SUMO_FLAT['sumo_minor_speed'], "the ego road's speed "
              'limit (m/s)', 1.0, 40.0, read_only=True),
    ParamSpec('sumo_major_green_min_s', _SUMO_FLAT['sumo_major_green_min_s'],
              'minDur of the major green (s)', 0.1, 600.0, read_only=True),
    ParamSpec('sumo_major_green_max_s', _SUMO_FLAT['sumo_major_green_max_s'],
              'maxDur of the major green (s)', 0.1, 600.0, read_only=True),
    ParamSpec('sumo_minor_green_min_s', _SUMO_FLAT['sumo_minor_green_min_s'],
              "minDur of the ego's green (s)", 0.1, 600.0, read_only=True),
    ParamSpec('sumo_minor_green_max_s', _SUMO_FLAT['sumo_minor_green_max_s'],
              "maxDur of the ego's green (s)", 0.1, 600.0, read_only=True),
    ParamSpec('sumo_all_red_s', _SUMO_FLAT['sumo_all_red_s'], 'all-red after each yellow (s)',
              0.0, 10.0, read_only=True),
    ParamSpec('sumo_max_gap_s', _SUMO_FLAT['sumo_max_gap_s'], 'passing time that extends a '
              'green (s)', 0.1, 30.0, read_only=True),
    ParamSpec('sumo_detector_gap_s', _SUMO_FLAT['sumo_detector_gap_s'], 'detector distance '
              'ahead of the stop line, in s of travel', 0.1, 30.0, read_only=True),
    ParamSpec('sumo_step_s', _SUMO_FLAT['sumo_step_s'], "SUMO's step (s)", 0.01, 1.0,
              read_only=True),
    ParamSpec('sumo_start_s', _SUMO_FLAT['sumo_start_s'], "where the ego enters (bench s, m)",
              -1000.0, 1000.0, read_only=True),
    ParamSpec('sumo_warmup_s', _SUMO_FLAT['sumo_warmup_s'], 'SUMO runs alone this long first '
              '(s)', 0.0, 3600.0, read_only=True),
    ParamSpec('sumo_dir', '', 'where the SUMO network is written (the run directory); empty: '
              'a temporary directory', read_only=True),
    ParamSpec('sumo_stall_s', 2.0, 'a SPaT tick (SUMO step and document) still running after '
              'this long ends the node (faulthandler: "Timeout", where it hung, exit 1): a '
              'hung SUMO must not freeze the SPaT silently (s)', 0.1, 60.0, read_only=True),
    ParamSpec('sumo_fault_after_s', 0.0, 'fault injection (tests): SUMO fails this long after '
              'the start (s); 0 = never', 0.0, 1e6, read_only=True),
    ParamSpec('sumo_fault', 'stop', 'fault injection (tests): stop (the simulation is gone) '
              'or stall (its step never returns)', read_only=True, choices=SUMO_FAULTS),
    # The vehicle ahead, published on /perception/lead (eco_common.lead)
    ParamSpec('lead_source', 'none', 'none: no vehicle ahead; script: the lead_* script below '
              '(spat_sim.lead_script); sumo: the nearest SUMO vehicle ahead of the ego',
              read_only=True, choices=LEAD_SOURCES),
    ParamSpec('lead_period_s', 0.1, 'lead publication period (s)', 0.01, 1.0, read_only=True),
    *(ParamSpec(key, getattr(_LEAD, name), f'lead script: {name} (spat_sim.lead_script; '
                'times after t0, s; speeds m/s; rates m/s²; a change at -1 s: none)',
                read_only=True, choices=PLACEMENTS if name == 'placement' else None)
      for key, name in LEAD_SCRIPT_FIELDS.items()),
)


class SpatSimNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__(NODE_NAME, **node_kwargs)
        try:
            self.values = declare_all(self, PARAMS)
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as err:
            # Should rclpy refuse an override in a way declare_all does not translate, it is
            # still a configuration error: exit code 2 with the reason, not a traceback.
            raise ParameterError(f'invalid parameters: {err}') from None
        v = self.values
        now = self._now()
        try:
            core = make_spat_core(v, now)
        except CONFIG_ERRORS as err:
            raise ParameterError(f'invalid parameters: {err}') from None
        self.generator, self.channel = core.generator, core.channel
        self.record = getattr(self.generator, 'record', None)   # source sumo: the truth
        self.exit_code = 0
        self._actuations_sent = 0
        self.published = 0
        self._reported_changes = 0
        self._delivery_timer = None
        self._delivery_at = 0.0

        self.rsu = None
        self.publisher = None
        if v['v2x_transport'] == 'ros':
            self.publisher = self.create_publisher(String, SPAT, qos_for(SPAT))
        else:
            try:
                self.rsu = RsuEmulator(RsuConfig(
                    v['rsu_address'], v['rsu_port'], v['rsu_station_id'],
                    v['rsu_clock_offset_s'], v['v2x_transport'],
                    tuple(f for f in v['rsu_j2735_asn1'] if f)))
            except ValueError as err:  # J2735 ASN.1 that does not load
                raise ParameterError(f'invalid parameters: {err}') from None
            self.get_logger().info(
                f'RSU emulator: {v["v2x_transport"]} datagrams to udp {v["rsu_address"]}:'
                f'{v["rsu_port"]}, station {v["rsu_station_id"]}, clock '
                f'{-v["rsu_clock_offset_s"]:+.3f} s')
        self.truth_publisher = None if self.record is None else \
            self.create_publisher(String, SPAT_TRUTH, qos_for(SPAT_TRUTH))
        self.create_subscription(Odometry, ODOM, self._on_odom, qos_for(ODOM))
        self.add_post_set_parameters_callback(self._on_params_set)
        self.timer = self.create_timer(v['publish_period_s'], self._tick)
        # the vehicle ahead (a script, or SUMO's nearest vehicle), on /perception/lead
        self.lead_source = core.lead
        self.lead_publisher = None
        if self.lead_source is not None:
            self.lead_publisher = self.create_publisher(JointTrajectory, LEAD, qos_for(LEAD))
            self.lead_timer = self.create_timer(core.lead_period_s, self._publish_lead)
        # the watchdog of a hung SUMO: faulthandler's, a C thread that needs no GIL
        # (libsumo holds the GIL while it computes, so no Python thread could see the hang)
        self._stall_s = float(v['sumo_stall_s']) if self.record is not None else 0.0
        if self.record is not None:
            self.get_logger().info(f'{self.generator.describe()}, period '
                                   f'{v["publish_period_s"]} s')
        else:
            plan = self.generator.plan
            self.get_logger().info(
                f'plan red {plan.red_s} / green {plan.green_s} / yellow {plan.yellow_s} s '
                f'(cycle {plan.cycle_s:.3f} s), stop line {plan.stop_line} m, anchor '
                f'{v["anchor"]}, trigger {v["trigger_mode"]}, extension '
                f'{v["red_extension_s"]} s (bound {v["max_extension_s"]} s), period '
                f'{v["publish_period_s"]} s')
        self._tick()  # the latched document is there from the first moment

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odom(self, msg: Odometry) -> None:
        t = to_sec(msg.header.stamp)
        if t <= 0.0:
            t = self._now()
        sample = OdomSample(t, msg.pose.pose.position.x, msg.twist.twist.linear.x)
        if not sample.valid:
            self.get_logger().warning('odometry with NaN/inf ignored', throttle_duration_sec=5.0)
            return
        self.generator.on_odom(sample)
        if self.lead_source is not None and self.lead_source is not self.generator:
            self.lead_source.on_odom(sample)
        self._log_changes()

    def _watched(self, call, now: float):
        """`call(now)` under the hung-SUMO watchdog (faulthandler's, a C thread that needs
        no GIL); a SUMO that fails ends the node with its own code: (ok, result)."""
        if self._stall_s:
            faulthandler.dump_traceback_later(self._stall_s, exit=True, file=sys.stderr)
        try:
            return True, call(now)
        except SumoFault as err:
            # no SPaT from now on: the planner and tracker see it go stale and stop at the
            # line; this node ends with its own code, which the supervisor reports
            self.exit_code = SUMO_FAULT_EXIT
            self.get_logger().error(f'{err}; SPaT stops (exit {SUMO_FAULT_EXIT})')
            self.timer.cancel()
            rclpy.shutdown(context=self.context)
            return False, None
        finally:
            if self._stall_s:
                faulthandler.cancel_dump_traceback_later()

    def _publish_lead(self) -> None:
        if self.exit_code:
            return
        now = self._now()
        ok, lead = self._watched(self.lead_source.lead, now)
        if ok:
            self.lead_publisher.publish(lead_to_msg(lead, now))

    def _tick(self) -> None:
        if self.exit_code:
            return
        now = self._now()
        ok, doc = self._watched(self.generator.document, now)
        if not ok:
            return
        self._log_changes()
        if self.truth_publisher is not None:
            actuations = self.record.actuations[self._actuations_sent:]
            self._actuations_sent = len(self.record.actuations)
            self.truth_publisher.publish(String(data=signal_truth.encode(
                self.record.states[-1], self.record.starts[-1], self.record.final_until,
                actuations, doc.intersection_id, doc.groups[0].id)))
        self.channel.send(doc, now)
        self._deliver(now)

    def close(self) -> None:
        """Stop SUMO with the node (run_node calls this at shutdown)."""
        close = getattr(self.generator, 'close', None)
        if callable(close):
            close()
        if self.rsu is not None:
            self.rsu.close()

    def _deliver(self, now: float) -> None:
        for doc in self.channel.due(now):
            if self.rsu is None:
                self.publisher.publish(String(data=codec.encode(doc)))
            elif not self.rsu.send(doc):
                self.get_logger().error(f'RSU emulator: {self.rsu.last_error}',
                                        throttle_duration_sec=5.0)
                continue
            self.published += 1
        nxt = self.channel.next_delivery()
        if nxt is None or (self._delivery_timer is not None and self._delivery_at <= nxt):
            return
        # One-shot timer for the earliest pending delivery: latency is not a multiple of the
        # period in general, and with jitter a newer document may be due before an older one.
        self._cancel_delivery_timer()
        self._delivery_at = nxt
        self._delivery_timer = self.create_timer(max(nxt - now, 1e-4), self._on_delivery)

    def _cancel_delivery_timer(self) -> None:
        if self._delivery_timer is not None:
            self.destroy_timer(self._delivery_timer)
            self._delivery_timer = None

    def _on_delivery(self) -> None:
        self._cancel_delivery_timer()
        self._deliver(self._now())

    def _log_changes(self) -> None:
        for change in self.generator.changes[self._reported_changes:]:
            self.get_logger().info(f'revision {change.revision}: {change.reason}')
        self._reported_changes = len(self.generator.changes)

    def _on_params_set(self, params) -> None:
        changed = {p.name: p.value for p in params if p.name in RUNTIME}
        if not changed:
            return
        self.values.update(changed)
        self.channel.stale = self.values['stale']
        self.channel.reconfigure(channel_config(self.values))
        self.get_logger().info(f'V2X degradation changed: {changed}')


def main(args=None) -> int:
    return run_node(lambda: SpatSimNode(), args)


if __name__ == '__main__':
    raise SystemExit(main())
