"""One test of the bench in simulated time, without ROS: the lockstep simulator.

It composes the pure cores of the full graph, unchanged, on one 10 ms clock:

    EcuCore (vehicle model, 100 Hz, disturbances) --report frames--> BridgeCore --odom-->
        SpatGenerator.on_odom (t0 anchor, red-extension trigger)
        planner ego state (every δ: plugin.plan(ego, SignalView(latest received SPaT)))
        TrackerCore.on_state -> tick (50 Hz, state-triggered as the node) --command frames-->
    EcuCore.on_frame
    SpatGenerator.document every publish period -> V2xChannel -> eco_spat/1 encode/decode

Frames go through the real DBW codec (counters, CRC) and the ECU's enable handshake, so
the command path is the full graph's. The lifecycle is the full graph's too: the ECU holds
the car at s0 until the tracker has engaged it, the tracker holds the entry speed until
s >= 0, t0 is that crossing (the SPaT anchor), the run ends at stop_line + exit_distance or
the time limit. The evaluation is eval_recorder.evaluate.evaluate_run over a RunData built
from what a recorder would have stored (odometry, plans, SPaT at receive time), so its
figures are those eco-eval would give. Differences from the full graph:
docs/packages/eval_recorder_lockstep.md.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from dbw_can_bridge.bridge_core import BridgeCore
from dbw_can_bridge.codec import CounterCheck, DbwCodec, Decoded
from dbw_can_bridge.ecu import EcuConfig, EcuCore
from dbw_can_bridge.vehicle_model import Disturbances, VehicleParams, load_vehicle_params
from eco_common.spat_codec import SpatDocument
from eco_common.trajectory import EgoState, Trajectory
from eco_control_pkg.controller import Mode
from eco_control_pkg.frames import CommandFrames
from eco_control_pkg.handshake import EnableHandshake
from eco_control_pkg.parameters import SPEC_BY_NAME, load_tracker_yaml, make_controller
from eco_control_pkg.tracker import TrackerCore
from eco_planner_pkg.plugin_api import (
    DEFAULT_GREEN_START_MARGIN,
    META_CASE,
    META_FALLBACK,
    META_STATUS,
    META_T_ARRIVAL,
    META_V_ARRIVAL,
    PlannerLimits,
    SignalView,
)
from eco_planner_pkg.registry import load_planner
from eco_planner_pkg.replan_start import ContinuityConfig, replan_start
from spat_sim.actuation import ExtensionConfig
from spat_sim.anchor import OdomSample as SpatOdom
from spat_sim.degradation import ChannelConfig, V2xChannel
from spat_sim.generator import GeneratorConfig, SpatGenerator
from spat_sim.signal_plan import SignalPlan

from eco_common import spat_codec
from eval_recorder import metrics as M
from eval_recorder.bag_reader import RunData, Series
from eval_recorder.evaluate import EvalOptions, RunReport, evaluate_run
from eval_recorder.lockstep_card import CardSectionError, resolve_card

PHYSICS_DT_S = 0.01       # the ECU's physics tick and the VEHICLE_STATE period
START_TIME_S = 100.0      # simulated ROS time of the start (any epoch works; > 0 like ROS)
# A wall-clock deadline has no meaning when a solve takes no simulated time, and it would
# make the result depend on the host's load; lockstep runs keep the solver's own iteration
# cap as the only bound unless the card sets the deadline.
LOCKSTEP_DEADLINE_MS = 10000.0
_EPS = 1e-9

TRIGGER_MODES = {'arrival': 'distance', 'time': 'time', 'none': 'none'}
PLANNER_NODE_KEYS = ('replan_period', 'dt', 'spat_timeout', 'ego_timeout', 'signal_group',
                     'conservative', 'stop_dwell', 'green_start_margin')
CONTINUITY_KEYS = {'enabled': bool, 'max_position_error': float, 'max_speed_error': float}
# parameters of another plugin than the one run are carried by a card without effect
PLUGIN_NAMES = ('stop_and_go', 'analytical', 'optimization')
LIMIT_KEYS = ('v_exp', 'v_max', 'a_min', 'a_max', 'j_min', 'j_max', 'stop_line', 'exit_s', 'dt')
SPAT_EXTRA_KEYS = ('red_offset', 'intersection_id', 'group_id', 'anchor_tolerance_s',
                   'provisional_anchor_tolerance_s', 'horizon_cycles', 'max_extension_s',
                   'extension_repeat', 'stale')


@dataclass(frozen=True)
class PlannerNodeSettings:
    """What eco_planner_node decides around the plugin call (its ParamSpec defaults)."""
    replan_period: float = 0.1
    spat_timeout: float = 1.0
    ego_timeout: float = 0.5
    signal_group: int = -1
    conservative: bool = False
    stop_dwell: float = 2.0
    green_start_margin: float = DEFAULT_GREEN_START_MARGIN
    continuity: ContinuityConfig = field(default_factory=ContinuityConfig)


@dataclass(frozen=True)
class LockstepConfig:
    """Everything one lockstep run depends on. `seed` seeds every random draw (the ECU's
    sensor noise and report jitter, the V2X loss, latency jitter and noise), as run.seed
    does in a card; the seeds inside `channel` and `disturbances` are replaced by it."""
    name: str = 'lockstep'
    planner: str = 'optimization'
    planner_params: Mapping[str, Any] = field(default_factory=dict)  # limits + plugin params
    planner_node: PlannerNodeSettings = field(default_factory=PlannerNodeSettings)
    signal: SignalPlan = field(default_factory=SignalPlan)
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)
    extension: ExtensionConfig = field(default_factory=ExtensionConfig)
    channel: ChannelConfig = field(default_factory=ChannelConfig)
    stale: bool = False
    publish_period_s: float = 0.1
    vehicle: VehicleParams | str = 'default'
    disturbances: Disturbances = field(default_factory=Disturbances)
    ecu: EcuConfig = field(default_factory=EcuConfig)
    tracker: Mapping[str, Any] = field(default_factory=dict)  # tracker.yaml values (overrides)
    exit_distance: float = 30.0
    time_limit_s: float = 120.0
    end_on_exit: bool = True      # False: run until the time limit (card run.limits.end_on_exit)
    kind: str = 'resilience'
    w1: float = 1.0
    w2: float = 1.0
    seed: int = 1

    @property
    def stop_line(self) -> float:
        return self.signal.stop_line

    @property
    def exit_s(self) -> float:
        return self.signal.stop_line + self.exit_distance

    @classmethod
    def from_card(cls, data: dict | None = None,
                  overrides: dict[str, Any] | None = None) -> LockstepConfig:
        """From eco_bringup card sections (a plain dict) plus dotted overrides."""
        return _config_from_card(resolve_card(data, overrides))

    def evaluation_card(self) -> dict:
        """The card fields eco-eval reads (window, J^B limits, kind, weights)."""
        limits = {k: self.planner_params[k] for k in LIMIT_KEYS if k in self.planner_params}
        if float(limits.get('v_max', 1.0)) <= 0:
            limits.pop('v_max')  # the node's "v_exp + 1"; PlannerLimits wants it absent
        return {'name': self.name,
                'scenario': {'stop_line': self.stop_line, 'exit_distance': self.exit_distance},
                'planner': {'plugin': self.planner, 'params': limits},
                'run': {'kind': self.kind, 'seed': self.seed},
                'evaluation': {'w1': self.w1, 'w2': self.w2}}


@dataclass(frozen=True)
class StopLineCrossing:
    """When the executed (true) motion crossed the stop line and the real signal then."""
    t: float | None
    state: str            # ground-truth phase from the generator's timeline, '' if no crossing
    speed: float = math.nan
    # signed distance in time to the nearest edge of a green: >= 0 is the time since the
    # green began; < 0 is how long before the red (or yellow) ended the line was crossed
    margin_s: float = math.nan


@dataclass
class LockstepResult:
    config: LockstepConfig
    executed: Series                     # /vehicle/odom as the bridge publishes it
    truth: Series                        # the vehicle model's own state, every physics tick
    plans: list[Trajectory]              # every plan, stamp = planning time
    spat: list[tuple[float, SpatDocument]]  # (receive time, document), as recorded
    spat_generated: int
    planner_status: list[tuple[float, dict[str, str]]]
    t0: float | None
    end_reason: str
    sim_time_s: float
    wall_time_s: float
    crossing: StopLineCrossing
    revisions: list[int]                 # revisions the planner received
    tracker_modes: dict[str, int]        # control steps per mode
    tracker_errors: list[tuple[float, str]]  # (time, reason) of the first step of each reason
    report: RunReport | None = None
    evaluation_error: str = ''

    def indicator(self) -> float | None:
        """R or G (the first indicator of the run's kind), None when undefined."""
        if self.report is None or not self.report.indicators:
            return None
        return self.report.indicators[0].value


# ------------------------------------------------------------------------------ the run

class _TrackerClock:
    """eco_tracker_node's step timing: right after a fresh state (at most every
    min_command_interval_s), else the timer after command_fallback_periods periods."""

    def __init__(self, values: Mapping[str, Any]):
        self.period = 1.0 / float(values['control_rate_hz'])
        self.on_state = bool(values['command_on_state'])
        self.min_interval = float(values['min_command_interval_s'])
        self.fallback = float(values['command_fallback_periods']) * self.period
        self.last_step = -math.inf
        self.last_state = -math.inf

    def due(self, now: float, fresh_state: bool) -> bool:
        since = now - self.last_step
        if fresh_state:
            self.last_state = now
        if not self.on_state:
            return since >= self.period - _EPS
        if fresh_state and since >= self.min_interval - _EPS:
            return True
        if now - self.last_state > 1.5 * self.period:
            return since >= 0.75 * self.period - _EPS
        return since >= self.fallback - _EPS

    def stepped(self, now: float) -> None:
        self.last_step = now


def _tracker_values(overrides: Mapping[str, Any]) -> dict[str, Any]:
    values = load_tracker_yaml()
    unknown = sorted(set(overrides) - set(SPEC_BY_NAME))
    if unknown:
        raise ValueError(f'unknown tracker parameters {unknown}')
    values.update(overrides)
    problems = [f'{k}: {r}' for k, v in values.items() if (r := SPEC_BY_NAME[k].problem(v))]
    if problems:
        raise ValueError('tracker parameters: ' + '; '.join(problems))
    return values


def _signal_view(doc: SpatDocument | None, now: float, s: PlannerNodeSettings) -> SignalView:
    if doc is None:
        return SignalView.unavailable()
    stale = now - doc.stamp > s.spat_timeout
    group = None if s.signal_group < 0 else s.signal_group
    return SignalView(doc, group, s.conservative, stale, s.stop_dwell, s.green_start_margin)


def _status(plan: Trajectory, view: SignalView, doc: SpatDocument | None, now: float,
            solve_ms: float, planner: str) -> dict[str, str]:
    meta = plan.meta
    t_arr, v_arr = meta.get(META_T_ARRIVAL), meta.get(META_V_ARRIVAL)
    return {'plugin': planner, 'solve_ms': f'{solve_ms:.3f}',
            'status': str(meta.get(META_STATUS, 'ok')),
            'fallback': str(bool(meta.get(META_FALLBACK, False))).lower(),
            't_arrival': f'{t_arr:.3f}' if t_arr is not None else '',
            'v_arrival': f'{v_arr:.3f}' if v_arr is not None else '',
            'case': str(meta.get(META_CASE, '')), 'spat_revision': str(view.revision),
            'spat_age_ms': f'{(now - doc.stamp) * 1e3:.1f}' if doc is not None else ''}


def _series(rows: list[tuple[float, float, float, float]]) -> Series:
    arr = np.asarray(rows, dtype=float).reshape(-1, 4)
    return Series(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3])


def run_lockstep(config: LockstepConfig, evaluate: bool = True) -> LockstepResult:
    """Run one test in simulated time; deterministic for a given config (and seed)."""
    wall_start = time.perf_counter()
    t_start = START_TIME_S
    seed = int(config.seed)
    codec = DbwCodec()
    params = config.vehicle if isinstance(config.vehicle, VehicleParams) \
        else load_vehicle_params(config.vehicle)
    ecu_cfg = dataclasses.replace(config.ecu, physics_dt_s=PHYSICS_DT_S)
    ecu = EcuCore(params, ecu_cfg, dataclasses.replace(config.disturbances, seed=seed), codec,
                  t0=t_start)
    bridge = BridgeCore(codec)

    tv = _tracker_values(config.tracker)
    # assembled as eco_tracker_node assembles it (eco_control_pkg/node.py)
    tracker = TrackerCore(make_controller(tv), CommandFrames(codec),
                          EnableHandshake(auto_enable=tv['auto_enable'],
                                          system_period_s=tv['system_cmd_period_s'],
                                          enable_retry_s=tv['enable_retry_s'],
                                          heartbeat=tv['system_heartbeat']),
                          signal_group_id=tv['signal_group_id'] or None)
    tracker_check = CounterCheck(resync_after_s=0.5)
    clock = _TrackerClock(tv)

    planner_params = dict(config.planner_params)
    if config.planner == 'optimization':
        planner_params.setdefault('deadline_ms', LOCKSTEP_DEADLINE_MS)
    planner_params.setdefault('stop_line', config.stop_line)
    planner_params.setdefault('exit_s', config.exit_s)
    planner = load_planner(config.planner, planner_params)
    node = config.planner_node
    generator = SpatGenerator(config.signal, config.extension, config.generator, t_start)
    channel = V2xChannel(dataclasses.replace(config.channel, seed=seed), t_start)
    channel.stale = config.stale

    executed: list[tuple[float, float, float, float]] = []
    truth: list[tuple[float, float, float, float]] = []
    plans: list[Trajectory] = []
    spat: list[tuple[float, SpatDocument]] = []
    status: list[tuple[float, dict[str, str]]] = []
    modes: dict[str, int] = {}
    errors: list[tuple[float, str]] = []
    last_error = ''
    latest_doc: SpatDocument | None = None
    ego: EgoState | None = None
    ego_received = -math.inf
    t0: float | None = None
    generated = 0
    next_publish = t_start
    next_replan = t_start
    end_reason = 'time limit'
    exit_s = config.exit_s
    n_ticks = int(math.ceil(config.time_limit_s / PHYSICS_DT_S))

    for k in range(n_ticks + 1):
        now = round(t_start + k * PHYSICS_DT_S, 9)
        fresh_state = False
        for msg in ecu.step(now):
            sample = bridge.on_frame(msg, now)
            if sample is None:
                frame = codec.decode(msg, tracker_check, now)
                if isinstance(frame, Decoded) and frame.name == 'SYSTEM_RPT':
                    tracker.on_report(frame, now)
                continue
            executed.append((sample.stamp, sample.s, sample.v, sample.a))
            ego = EgoState(sample.s, sample.v, sample.a, sample.stamp)
            ego_received = now
            tracker.on_state(ego)
            generator.on_odom(SpatOdom(sample.stamp, sample.s, sample.v))
            fresh_state = True
        vs = ecu.vehicle_state
        truth.append((now, vs.s, vs.v, vs.a))
        if t0 is None and generator.entry.fixed:
            t0 = generator.entry.anchor

        if now >= next_publish - _EPS:
            channel.send(generator.document(now), now)
            generated += 1
            next_publish = round(next_publish + config.publish_period_s, 9)
        for doc in channel.due(now):
            # through the wire format, as every consumer of /spat gets it
            received = spat_codec.decode(spat_codec.encode(doc))
            spat.append((now, received))
            latest_doc = received
            tracker.on_spat(received)

        if now >= next_replan - _EPS:
            next_replan = round(next_replan + node.replan_period, 9)
            if ego is not None and now - ego_received <= node.ego_timeout:
                view = _signal_view(latest_doc, now, node)
                solve_start = time.perf_counter()
                start = replan_start(ego, plans[-1] if plans else None, now, node.continuity)
                plan = planner.plan(start.state, view, now)
                solve_ms = (time.perf_counter() - solve_start) * 1e3
                plans.append(plan)
                status.append((now, _status(plan, view, latest_doc, now, solve_ms,
                                            config.planner)))
                tracker.on_plan(plan)

        if clock.due(now, fresh_state):
            clock.stepped(now)
            result = tracker.tick(now)
            for frame in result.frames:
                ecu.on_frame(frame, now)
                tracker.frames.commit(frame)
            out = result.output
            modes[out.mode.value] = modes.get(out.mode.value, 0) + 1
            if out.error and out.error != last_error:
                errors.append((now, out.error))
            last_error = out.error

        if config.end_on_exit and executed and executed[-1][1] >= exit_s:
            end_reason = 'exit point reached'
            break

    exec_series = _series(executed)
    truth_series = _series(truth)
    crossing = _stop_line_crossing(truth_series, generator, config.stop_line)
    result = LockstepResult(
        config=config, executed=exec_series, truth=truth_series, plans=plans, spat=spat,
        spat_generated=generated, planner_status=status, t0=t0, end_reason=end_reason,
        sim_time_s=float(truth_series.t[-1] - t_start), wall_time_s=0.0, crossing=crossing,
        revisions=sorted({doc.revision for _t, doc in spat}), tracker_modes=modes,
        tracker_errors=errors)
    if evaluate:
        try:
            result.report = evaluate_run(to_run_data(result), EvalOptions())
        except M.EvaluationError as err:
            result.evaluation_error = str(err)
    result.wall_time_s = time.perf_counter() - wall_start
    return result


def _stop_line_crossing(truth: Series, generator: SpatGenerator,
                        stop_line: float) -> StopLineCrossing:
    t = M.crossing_time(truth.t, truth.s, stop_line)
    if t is None or truth.s[0] >= stop_line:
        return StopLineCrossing(None, '')
    # the generator's final timeline holds every extension that fired: the signal as it ran
    phase = generator.timeline.phase_at(t)
    margin = t - phase.start if phase.state == 'green' else t - phase.end
    return StopLineCrossing(t, phase.state, float(np.interp(t, truth.t, truth.v)), margin)


def to_run_data(result: LockstepResult) -> RunData:
    """What a recorder would have stored for this run, in eco-eval's input type."""
    counts = {'/vehicle/odom': len(result.executed), '/vehicle/accel': len(result.executed),
              '/planning/trajectory': len(result.plans), '/spat': len(result.spat),
              '/planning/status': len(result.planner_status)}
    return RunData(source=result.config.name, files=[], executed=result.executed,
                   plans=sorted(result.plans, key=lambda p: p.stamp), spat=list(result.spat),
                   spat_rejected=0, plans_rejected=0, card=result.config.evaluation_card(),
                   metadata={}, topic_counts=counts, planning_status=result.planner_status,
                   notes=['lockstep simulation (simulated time, no ROS graph)'])


def tracking_bound_m(config: LockstepConfig) -> float:
    """The tracker's own tracking-error limit (an ERROR above it), from its parameters."""
    return float(_tracker_values(config.tracker)['tracking_error_limit_m'])


# ------------------------------------------------------------------- card -> config

def _config_from_card(card: dict) -> LockstepConfig:
    sc, veh, run = card['scenario'], card['vehicle'], card['run']
    sig, ext, v2x = sc['signal'], sc['red_extension'], sc['v2x']
    stop_line = float(sc['stop_line'])
    exit_s = stop_line + float(sc['exit_distance'])
    seed = int(run['seed'])

    spat = {'red_offset': 0.0, 'intersection_id': 1, 'group_id': 1,
            'anchor_tolerance_s': 0.001, 'provisional_anchor_tolerance_s': 0.05,
            'horizon_cycles': 2, 'max_extension_s': max(6.0, float(ext['seconds'])),
            'extension_repeat': False, 'stale': False}
    unknown = sorted(set(sc['spat_params']) - set(SPAT_EXTRA_KEYS))
    if unknown:
        raise CardSectionError(f'scenario.spat_params: not supported in lockstep: {unknown} '
                               f'(supported: {", ".join(SPAT_EXTRA_KEYS)})')
    spat.update(sc['spat_params'])
    if ext['trigger'] not in TRIGGER_MODES:
        raise CardSectionError(f'scenario.red_extension.trigger: {ext["trigger"]!r} is not '
                               f'one of {", ".join(TRIGGER_MODES)}')
    signal = SignalPlan(red_s=float(sig['red_s']), yellow_s=float(sig['yellow_s']),
                        green_s=float(sig['green_s']), red_offset_s=float(spat['red_offset']),
                        intersection_id=int(spat['intersection_id']),
                        group_id=int(spat['group_id']), stop_line=stop_line)
    generator = GeneratorConfig(
        anchor_mode='vehicle_entry' if sig['anchor'] == 't0' else 'absolute',
        cycle_start=float(sig['cycle_start']),
        anchor_tolerance_s=float(spat['anchor_tolerance_s']),
        provisional_anchor_tolerance_s=float(spat['provisional_anchor_tolerance_s']),
        horizon_cycles=int(spat['horizon_cycles']))
    extension = ExtensionConfig(mode=TRIGGER_MODES[ext['trigger']],
                                red_extension_s=float(ext['seconds']),
                                max_extension_s=float(spat['max_extension_s']),
                                trigger_distance_m=float(ext['distance']),
                                trigger_time_s=float(ext['time']),
                                repeat=bool(spat['extension_repeat']))
    channel = ChannelConfig(latency_s=float(v2x['latency_s']),
                            latency_jitter_s=float(v2x['latency_jitter_s']),
                            loss_probability=float(v2x['loss']),
                            likely_end_noise_s=float(v2x['noise_s']),
                            stale_after_s=float(v2x['stale_after_s']), seed=seed)

    # planner: node settings, limits and the plugin's own parameters (prefix stripped)
    plugin = str(card['planner']['plugin'])
    node_values: dict[str, Any] = {}
    plugin_params: dict[str, Any] = {}
    limits = PlannerLimits(stop_line=stop_line, exit_s=exit_s).as_dict()
    limits['v_max'] = -1.0
    continuity: dict[str, Any] = {}
    for key, value in card['planner']['params'].items():
        if key in LIMIT_KEYS:
            limits[key] = value
        elif key in PLANNER_NODE_KEYS:
            node_values[key] = value
        elif key.startswith('continuity.') and key[11:] in CONTINUITY_KEYS:
            continuity[key[11:]] = CONTINUITY_KEYS[key[11:]](value)
        elif key.startswith(plugin + '.'):
            plugin_params[key[len(plugin) + 1:]] = value
        elif key.split('.', 1)[0] not in PLUGIN_NAMES:
            raise CardSectionError(f'planner.params.{key}: not a parameter of eco_planner_node')
        elif key == 'planner':
            raise CardSectionError('planner.params.planner: choose the plugin with planner.plugin')
        elif '.' not in key:
            raise CardSectionError(f'planner.params.{key}: not a parameter of eco_planner_node')
    if 'dt' in node_values:
        limits['dt'] = node_values.pop('dt')
    plugin_params.update(card['planner']['plugin_params'])
    node = PlannerNodeSettings(**{k: type(getattr(PlannerNodeSettings(), k))(v)
                                  for k, v in node_values.items()},
                               continuity=ContinuityConfig(**continuity))

    # vehicle, ECU and disturbances, as eco_bringup.nodeset.ecu_config maps them
    d = veh['disturbance']
    ecu_values: dict[str, Any] = {'s0': float(veh['start_s']), 'v0': float(veh['entry_speed'])}
    dist_values: dict[str, Any] = {
        'extra_delay_s': float(d['actuator_delay_s']), 'gain_error': float(d['gain_error']),
        'speed_noise_std': float(d['speed_noise']), 'speed_bias': float(d['speed_bias']),
        'accel_noise_std': float(d['accel_noise']), 'accel_bias': float(d['accel_bias']),
        'report_jitter_s': float(d['report_jitter_s'])}
    vehicle_name = 'default'
    for key, value in veh['ecu_params'].items():
        section, _, name = key.partition('.')
        if section == 'ecu' and name:
            ecu_values[name] = value
        elif section == 'disturbances' and name and name != 'seed':
            dist_values[name] = value
        elif key == 'vehicle':
            vehicle_name = str(value)
        else:
            raise CardSectionError(f'vehicle.ecu_params.{key}: not supported in lockstep '
                                   '(ecu.<key>, disturbances.<key> or vehicle)')
    vehicle = load_vehicle_params(vehicle_name)
    if float(d['actuator_lag_s']) > 0:
        dist_values['throttle_tau_s'] = vehicle.throttle_tau_s + float(d['actuator_lag_s'])
        dist_values['brake_tau_s'] = vehicle.brake_tau_s + float(d['actuator_lag_s'])
    if float(d['grade_pct']) != 0.0:
        vehicle = dataclasses.replace(vehicle, name=f'{vehicle.name}-graded',
                                      grade_pct=float(d['grade_pct']))

    if veh['bridge_params']:
        raise CardSectionError('vehicle.bridge_params: not supported in lockstep (the bridge '
                               f'core runs with its defaults): {sorted(veh["bridge_params"])}')
    tracker = {'entry_speed': float(veh['entry_speed']), 'stop_line': stop_line}
    tracker.update(card['tracker']['params'])
    limits_section = run['limits']
    return LockstepConfig(
        name=str(card['name']), planner=plugin, planner_params={**limits, **plugin_params},
        planner_node=node, signal=signal, generator=generator, extension=extension,
        channel=channel, stale=bool(spat['stale']), publish_period_s=float(v2x['period_s']),
        vehicle=vehicle, disturbances=Disturbances.from_mapping(dist_values),
        ecu=EcuConfig.from_mapping(ecu_values), tracker=tracker,
        exit_distance=float(sc['exit_distance']),
        time_limit_s=float(limits_section['time_s']),
        end_on_exit=bool(limits_section['end_on_exit']), kind=str(run['kind']),
        w1=float(card['evaluation']['w1']), w2=float(card['evaluation']['w2']), seed=seed)


def crossed_on_green(result: LockstepResult) -> bool:
    return result.crossing.t is not None and result.crossing.state == 'green'


def mode_share(result: LockstepResult, mode: Mode) -> float:
    total = sum(result.tracker_modes.values())
    return result.tracker_modes.get(mode.value, 0) / total if total else 0.0
