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
the time limit. The evaluation is eco_eval.evaluate.evaluate_run over a RunData built
from what a recorder would have stored (odometry, plans, SPaT at receive time), so its
figures are those eco-eval would give. The configuration is the full graph's too: every core
is built from `node_params(card)` (the one card mapping) through its package's factory,
and the red-light verdict is the supervisor's Lifecycle. Differences from the full graph:
docs/packages/eco_bringup_sim.md.
"""
from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from dbw_can_bridge.bridge_core import make_bridge_core
from dbw_can_bridge.codec import CounterCheck, Decoded
from dbw_can_bridge.ecu import EcuCore
from dbw_can_bridge.ecu_sim import make_ecu_core, settings_from_mapping
from dbw_can_bridge.vehicle_model import load_vehicle_params
from eco_bag.bag_reader import RunData, Series
from eco_common.gap_judge import GapVerdict
from eco_common.lead import LeadPrediction, lead_to_msg, msg_to_lead
from eco_common.params import resolve_values
from eco_common.signal_truth import red_extensions
from eco_common.spat_codec import SpatDocument
from eco_common.trajectory import EgoState, OdomSample, Trajectory
from eco_control_pkg.controller import Mode
from eco_control_pkg.parameters import SPECS as TRACKER_SPECS
from eco_control_pkg.parameters import make_tracker_core, profile_values
from eco_control_pkg.schedule import CommandSchedule, ScheduleConfig
from eco_eval.evaluate import EvalOptions, RunReport, evaluate_run, judge_gaps
from eco_planner_pkg.cycle import CycleResult, make_planner_cycle
from eco_planner_pkg.status import report_values
from spat_sim.factory import make_spat_core
from v2x_bridge.formats import decoder_for
from v2x_bridge.link import V2xLink
from v2x_bridge.receiver import V2xReceiver, receiver_config
from v2x_bridge.rsu import RsuConfig

from eco_bringup.card import EXTERNAL_PLANNER, Card, apply_overrides, parse_card
from eco_bringup.lifecycle import END_EXIT, END_TIME_LIMIT, END_TIMEOUT, Lifecycle, RecordedTruth
from eco_bringup.node_params import (
    BRIDGE,
    ECU,
    PLANNER,
    SPAT,
    TRACKER,
    V2X,
    create_run_key,
    nest,
    node_params,
    vehicle_overrides,
)
from eco_bringup.schema import CardError
from eco_bringup.sim.latency import MEASURED, PlanningLatency
from eco_bringup.sim.latency import NONE as NO_LATENCY
from eco_common import spat_codec
from eco_eval import metrics as M

PHYSICS_DT_S = 0.01       # the ECU's physics tick and the VEHICLE_STATE period
START_TIME_S = 100.0      # simulated ROS time of the start (any epoch works; > 0 like ROS)
# A wall-clock deadline has no meaning when a solve takes no simulated time, and it would
# make the result depend on the host's load; lockstep runs keep the solver's own iteration
# cap as the only bound unless the card sets the deadline.
LOCKSTEP_DEADLINE_MS = 10000.0
_EPS = 1e-9
DEFAULT_NAME = 'lockstep'
EXTERNAL_IN_LOCKSTEP = ('planner.plugin: external runs its planner as a process of its own, '
                        'which the lockstep cannot start: run it in the full graph (eco-run)')


@dataclass(frozen=True)
class LockstepConfig:
    """One lockstep run: the validated card and the flat parameters of every node, exactly
    as eco-run writes them into <run_dir>/params/ (`node_params(card)`)."""
    card: Card
    params: dict[str, dict[str, Any]] = field(compare=False)

    @classmethod
    def from_card(cls, data: dict | Card | None = None,
                  overrides: dict[str, Any] | list[str] | None = None) -> LockstepConfig:
        """From a Card, or card sections as a plain dict (name optional), plus dotted
        overrides; raises CardError with every problem, as eco-run does."""
        if isinstance(data, Card):
            data = data.to_dict()
        raw = dict(data or {})
        raw.setdefault('name', DEFAULT_NAME)
        raw = apply_overrides(raw, overrides)
        if (raw.get('planner') or {}).get('plugin') == EXTERNAL_PLANNER:
            raise CardError([EXTERNAL_IN_LOCKSTEP])  # before the card asks for its command
        card = parse_card(raw, 'lockstep card')
        return cls(card, lockstep_params(card))

    @property
    def name(self) -> str:
        return self.card.name

    @property
    def planner(self) -> str:
        return self.card.planner.plugin

    @property
    def seed(self) -> int:
        return self.card.run.seed

    @property
    def stop_line(self) -> float:
        return self.card.scenario.stop_line

    @property
    def exit_s(self) -> float:
        return self.card.exit_point

    def evaluation_card(self) -> dict:
        """The card eco-eval reads: the same dict eco-run writes as card.yaml."""
        return self.card.to_dict()


def lockstep_params(card: Card, run_dir: str | None = None) -> dict[str, dict[str, Any]]:
    """node_params(card, run_dir) with the one documented lockstep difference: the
    wall-clock deadlines (the node's plan_deadline_ms, the optimization plugin's own) are
    lifted unless the card sets them or its run.planning_latency charges planning time
    (sim/latency.py)."""
    params = node_params(card, run_dir)
    plugin = card.planner.plugin
    explicit = {**card.planner.params,
                **{f'{plugin}.{k}': v for k, v in card.planner.chosen_plugin_params().items()}}
    latency = card.run.planning_latency
    # with a latency model the node's deadline holds as in the car; the optimization
    # plugin's own wall-clock deadline stays lifted unless the call's wall time is the model
    lifted = (['plan_deadline_ms'] if latency == NO_LATENCY else []) + (
        ['optimization.deadline_ms'] if plugin == 'optimization' and latency != MEASURED
        else [])
    params[PLANNER] = {**params[PLANNER], **{key: LOCKSTEP_DEADLINE_MS for key in lifted
                                             if key not in explicit}}
    if plugin == EXTERNAL_PLANNER:
        raise CardError([EXTERNAL_IN_LOCKSTEP])
    if card.vehicle.bridge_params:
        raise CardError([f'vehicle.bridge_params.{k}: not supported in lockstep (the bridge '
                         'core runs with its defaults)' for k in sorted(card.vehicle.bridge_params)])
    return params


def tracker_values(config: LockstepConfig) -> dict[str, Any]:
    return resolve_values(TRACKER_SPECS, config.params[TRACKER])


def make_ecu(config: LockstepConfig, start_time: float) -> EcuCore:
    """The dbw_ecu_sim core, built as the process builds it (settings_from_mapping, then
    make_ecu_core) from the same nested config eco-run writes to params/ecu.yaml."""
    settings = settings_from_mapping(nest(config.params[ECU]), 'params[ecu]')
    settings = dataclasses.replace(
        settings, ecu=dataclasses.replace(settings.ecu, physics_dt_s=PHYSICS_DT_S))
    vehicle = load_vehicle_params(settings.vehicle)
    overrides = vehicle_overrides(config.card)
    if overrides:  # eco-run writes these into a copy of the vehicle file
        vehicle = dataclasses.replace(vehicle, name=f'{vehicle.name}-graded', **overrides)
    return make_ecu_core(settings, start_time, vehicle)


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
    # the tracker's safety envelope: its counts (envelope.COUNT_KEYS) and the speed it holds
    envelope: dict[str, int] = field(default_factory=dict)
    v_max: float = math.nan               # the tracker's v_max
    speed_margin: float = math.nan
    report: RunReport | None = None
    evaluation_error: str = ''
    latency_model: str = NO_LATENCY        # run.planning_latency as applied (sim/latency.py)
    # SUMO's signal as it ran, (state, start): the judge's and J^B's (signal_truth.py)
    signal_truth: list[tuple[str, float]] = field(default_factory=list)
    red_min_s: float = math.nan          # SUMO: the shortest red its program allows
    detector_actuations: list[float] = field(default_factory=list)  # SUMO: the major road's
    # the vehicle ahead: every report as the tracker received it, the gap judge's verdict,
    # and the source's own record of the lead (eco_common.lead.LeadSample)
    lead_reports: list[tuple[float, LeadPrediction | None]] = field(default_factory=list)
    gaps: GapVerdict = field(default_factory=GapVerdict)
    lead_truth: list = field(default_factory=list)
    # scenario.v2x.transport etsi_spatem: the bridge core's status at the end (counters,
    # rejections by reason, the clock offset), as /v2x/status reports it in the graph
    v2x_status: dict = field(default_factory=dict)

    @property
    def realised_extension_s(self) -> float:
        """SUMO: how much longer than its shortest the red the ego met lasted (the
        disturbance its actuated controller dealt); nan for a plan source."""
        first = red_extensions(self.signal_truth, self.red_min_s)[:1]
        return first[0] if first else math.nan

    @property
    def v_peak(self) -> float:
        """The highest true speed of the run (the vehicle model's, every physics tick)."""
        return float(np.max(self.truth.v)) if len(self.truth) else math.nan

    @property
    def v_over(self) -> float:
        """How far the true speed went above v_max (0 when it never did)."""
        return max(0.0, self.v_peak - self.v_max)

    def indicator(self) -> float | None:
        """R or G (the first indicator of the run's kind), None when undefined."""
        if self.report is None or not self.report.indicators:
            return None
        return self.report.indicators[0].value


# ------------------------------------------------------------------------------ the run

def _series(rows: list[tuple[float, float, float, float]]) -> Series:
    arr = np.asarray(rows, dtype=float).reshape(-1, 4)
    return Series(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3])


def make_v2x_link(params: dict[str, dict[str, Any]]) -> V2xLink | None:
    """The in-process V2X chain of a card whose SPaT goes through the bridge (None for
    the direct path): spat_sim's RSU settings and v2x_bridge_node's, from the one mapping."""
    if V2X not in params:
        return None
    spat, bridge = params[SPAT], params[V2X]
    rsu = RsuConfig(station_id=int(spat['rsu_station_id']),
                    clock_offset_s=float(spat['rsu_clock_offset_s']),
                    format=spat['v2x_transport'],
                    j2735_asn1=tuple(f for f in spat['rsu_j2735_asn1'] if f))
    return V2xLink(rsu, V2xReceiver(receiver_config(bridge), decoder_for(bridge)))


def run_lockstep(config: LockstepConfig, evaluate: bool = True) -> LockstepResult:
    """Run one test in simulated time; deterministic for a given config (and seed)."""
    wall_start = time.perf_counter()
    t_start = START_TIME_S
    card = config.card
    with tempfile.TemporaryDirectory(prefix='eco-lockstep-') as run_dir:
        # can.authentication: a fresh per-run key, written and mapped as eco-run does it;
        # the cores read it while they are built, so the directory goes right after
        cores = config
        if create_run_key(card, run_dir) is not None:
            cores = dataclasses.replace(config, params=lockstep_params(card, run_dir))
        ecu = make_ecu(cores, t_start)                   # as dbw_ecu_sim builds it
        bridge = make_bridge_core(cores.params[BRIDGE])  # as dbw_bridge_node builds it
        tv = tracker_values(cores)
        tracker = make_tracker_core(tv)                  # as eco_tracker_node builds it
    cycle = make_planner_cycle(config.params[PLANNER])  # as eco_planner_node builds it
    latency = PlanningLatency(cycle, card.run.planning_latency, card.run.planning_latency_ms)
    spat = make_spat_core(config.params[SPAT], t_start)  # as spat_sim_node builds it
    generator = spat.generator
    try:
        return _run(config, evaluate, wall_start, t_start, ecu, bridge, tv, tracker, cycle,
                    latency, spat)
    finally:
        if hasattr(generator, 'close'):  # SUMO's source: one simulation per process
            generator.close()


def _run(config, evaluate, wall_start, t_start, ecu, bridge, tv, tracker, cycle, latency,
         spat) -> LockstepResult:
    card = config.card
    schedule = CommandSchedule(ScheduleConfig.from_values(profile_values(tv)))
    tracker_codec = tracker.frames.codec
    tracker_check = CounterCheck(resync_after_s=0.5)
    # the report frames the tracker node's bus filter lets through (odometry comes by ROS)
    profile = tracker.frames.profile
    motion = set(profile.interpreter().motion_frames)
    tracker_ids = frozenset(tracker_codec.frame_id(name) for name in profile.report_frames
                            if name not in motion)
    published: list[tuple[float, CycleResult]] = []     # results not yet published
    replan_period = cycle.settings.replan_period
    planner_spat_limit = cycle.settings.spat_max_bytes
    tracker_spat_limit = int(tv['spat_max_bytes'])
    generator, channel = spat.generator, spat.channel
    v2x = make_v2x_link(config.params)                  # the V2X chain, if the card has it
    lead_source = spat.lead                             # the vehicle ahead, if any
    lead_period = spat.lead_period_s
    next_lead = t_start
    lead_reports: list[tuple[float, LeadPrediction | None]] = []
    record = getattr(generator, 'record', None)         # SUMO: the signal as it ran
    judged_by = None if record is None else RecordedTruth(record, generator.advance)
    lifecycle = Lifecycle.from_card(card, t_start, judged_by)  # the supervisor's judge

    executed: list[tuple[float, float, float, float]] = []
    truth: list[tuple[float, float, float, float]] = []
    plans: list[Trajectory] = []
    received_spat: list[tuple[float, SpatDocument]] = []
    status: list[tuple[float, dict[str, str]]] = []
    modes: dict[str, int] = {}
    errors: list[tuple[float, str]] = []
    last_error = ''
    t0: float | None = None
    generated = 0
    next_publish = t_start
    next_replan = t_start
    next_timer = t_start
    # named as eco-run's outcome names the same end (outcome.py): a time limit before the
    # exit point fails the run (TIMEOUT) unless the card runs to the time limit on purpose
    end_reason = END_TIMEOUT if card.run.limits.end_on_exit else END_TIME_LIMIT
    n_ticks = int(math.ceil(card.run.limits.time_s / PHYSICS_DT_S))

    def step_tracker(now: float) -> None:
        nonlocal last_error
        schedule.stepped(now)
        result = tracker.tick(now)
        for frame in result.frames:
            ecu.on_frame(frame, now)
            tracker.frames.commit(frame)
        out = result.output
        modes[out.mode.value] = modes.get(out.mode.value, 0) + 1
        if out.error and out.error != last_error:
            errors.append((now, out.error))
        last_error = out.error

    for k in range(n_ticks + 1):
        now = round(t_start + k * PHYSICS_DT_S, 9)
        fresh_state = False
        for msg in ecu.step(now):
            sample = bridge.on_frame(msg, now)
            if sample is None:
                if msg.arbitration_id in tracker_ids and not msg.is_extended_id:
                    frame = tracker_codec.decode(msg, tracker_check, now)
                    if isinstance(frame, Decoded):
                        tracker.on_report(frame, now)
                continue
            executed.append((sample.t, sample.s, sample.v, sample.a))
            tracker.on_state(EgoState(sample.s, sample.v, sample.a, sample.t))
            cycle.on_odom(sample.s, sample.v, sample.t, now)
            cycle.on_accel(sample.a)
            odom = OdomSample(sample.t, sample.s, sample.v)
            generator.on_odom(odom)
            if lead_source is not None and lead_source is not generator:
                lead_source.on_odom(odom)
            lifecycle.on_state(sample.t, sample.s, sample.v)
            fresh_state = True
        vs = ecu.vehicle_state
        truth.append((now, vs.s, vs.v, vs.a))
        if t0 is None and generator.entry.fixed:
            t0 = generator.entry.anchor

        if now >= next_publish - _EPS:
            channel.send(generator.document(now), now)
            generated += 1
            next_publish = round(next_publish + spat.publish_period_s, 9)
        for doc in channel.due(now):
            if v2x is not None:  # through SPATEM and the bridge's core, as in the graph
                doc = v2x.carry(doc, now)
                if doc is None:
                    continue
            # through the wire format, as every consumer of /spat gets it; the recorder and
            # the evaluator read any size, the planner and tracker nodes their spat_max_bytes
            wire = spat_codec.encode(doc)
            received = spat_codec.decode(wire)
            received_spat.append((now, received))
            if spat_codec.within_limit(wire, planner_spat_limit):
                cycle.on_spat(received)
            else:
                cycle.on_spat_rejected()
            if spat_codec.within_limit(wire, tracker_spat_limit):
                tracker.on_spat(received)

        if lead_source is not None and now >= next_lead - _EPS:
            next_lead = round(next_lead + lead_period, 9)
            # through the wire format, as the tracker and the planner node receive it
            received = msg_to_lead(lead_to_msg(lead_source.lead(now), now))
            lead_reports.append((now, received))
            tracker.on_lead(received, now)
            cycle.on_lead(received, now)

        if now >= next_replan - _EPS:
            next_replan = round(next_replan + replan_period, 9)
            published.append(latency.cycle_at(now))
            published.sort(key=lambda item: item[0])  # a deadline may outlast the period
        while published and published[0][0] <= now + _EPS:
            _at, result = published.pop(0)
            status.append((now, report_values(result.report)))
            if result.plan is not None:
                plans.append(result.plan)
                tracker.on_plan(result.plan)

        # The tracker steps last in the tick, so a plan made at `now` is followed from `now`
        # (in the graph it arrives within a few ms, well inside one 20 ms control period).
        if fresh_state and schedule.on_state(now):
            step_tracker(now)
        elif now >= next_timer - _EPS:
            next_timer = round(next_timer + schedule.config.period_s, 9)
            if schedule.on_timer(now):
                step_tracker(now)
        while next_timer <= now + _EPS:
            next_timer = round(next_timer + schedule.config.period_s, 9)

        if lifecycle.ended:
            end_reason = END_EXIT
            break

    exec_series = _series(executed)
    truth_series = _series(truth)
    result = LockstepResult(
        config=config, executed=exec_series, truth=truth_series, plans=plans,
        spat=received_spat, spat_generated=generated, planner_status=status, t0=t0,
        end_reason=end_reason, sim_time_s=float(truth_series.t[-1] - t_start),
        latency_model=latency.label,
        wall_time_s=0.0, crossing=_stop_line_crossing(lifecycle),
        revisions=sorted({doc.revision for _t, doc in received_spat}), tracker_modes=modes,
        tracker_errors=errors, envelope=tracker.controller.envelope_counts,
        v_max=float(tv['v_max']), speed_margin=float(tv['speed_margin']),
        signal_truth=[] if record is None else record.phases(),
        red_min_s=generator.scenario.ego_red_min_s if record is not None else math.nan,
        detector_actuations=[] if record is None else list(record.actuations),
        lead_reports=lead_reports,
        lead_truth=list(getattr(lead_source, 'lead_record', None) or []),
        v2x_status={} if v2x is None else v2x.receiver.status(now))
    # judged as eco-eval judges the bag: odometry by stamp, lead reports by receive time
    result.gaps = judge_gaps(to_run_data(result)) or GapVerdict()
    if evaluate:
        try:
            result.report = evaluate_run(to_run_data(result), EvalOptions())
        except M.EvaluationError as err:
            result.evaluation_error = str(err)
    result.wall_time_s = time.perf_counter() - wall_start
    return result


def _stop_line_crossing(lifecycle: Lifecycle) -> StopLineCrossing:
    """The supervisor's verdict: the interpolated odometry crossing, judged against the
    signal as it ran (the same SignalTruth, fed the same odometry)."""
    if lifecycle.crossing_time is None:
        return StopLineCrossing(None, '')
    return StopLineCrossing(lifecycle.crossing_time, lifecycle.crossing_state,
                            lifecycle.crossing_speed, lifecycle.crossing_margin_s)


def to_run_data(result: LockstepResult) -> RunData:
    """What a recorder would have stored for this run, in eco-eval's input type."""
    counts = {'/vehicle/odom': len(result.executed), '/vehicle/accel': len(result.executed),
              '/planning/trajectory': len(result.plans), '/spat': len(result.spat),
              '/planning/status': len(result.planner_status),
              '/perception/lead': len(result.lead_reports)}
    return RunData(source=result.config.name, files=[], executed=result.executed,
                   plans=sorted(result.plans, key=lambda p: p.stamp), spat=list(result.spat),
                   spat_rejected=0, plans_rejected=0, card=result.config.evaluation_card(),
                   metadata={}, topic_counts=counts, planning_status=result.planner_status,
                   notes=['lockstep simulation (simulated time, no ROS graph)'],
                   signal_truth=list(result.signal_truth),
                   detector_actuations=list(result.detector_actuations),
                   lead=list(result.lead_reports))


def tracking_bound_m(config: LockstepConfig) -> float:
    """The tracker's own tracking-error limit (an ERROR above it), from its parameters."""
    return float(tracker_values(config)['tracking_error_limit_m'])


def crossed_on_green(result: LockstepResult) -> bool:
    return result.crossing.t is not None and result.crossing.state == 'green'


def mode_share(result: LockstepResult, mode: Mode) -> float:
    total = sum(result.tracker_modes.values())
    return result.tracker_modes.get(mode.value, 0) / total if total else 0.0
