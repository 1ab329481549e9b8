"""Test cards: the typed description of one bench run.

A card is YAML. `load_card` validates it against the dataclasses below (every problem is
reported with its key path and the reason), `resolve` fixes everything the machine
decides (CAN transport, output directory, run name) so the result, written as card.yaml
into the run directory, reproduces the run. `node_params.node_params` is the one mapping of a
card onto node parameters; `nodeset.node_set` turns it into the processes that both eco-run
and the launch file start.
"""
from __future__ import annotations

import copy
import dataclasses
import os
import re
import shlex
import shutil
from dataclasses import dataclass
from pathlib import Path

import yaml
from spat_sim.factory import LEAD_SOURCES, SIGNAL_SOURCES
from spat_sim.lead_script import PLACEMENTS, LeadScriptConfig
from spat_sim.sumo.intersection import DEFAULT_WARMUP_S
from spat_sim.sumo.scenario import SumoScenario
from v2x_bridge.receiver import CLOCK_MODES
from v2x_bridge.receiver import DEFAULT_PORT as DEFAULT_V2X_PORT
from v2x_bridge.rsu import V2X_TRANSPORTS, RsuConfig

from eco_bringup.schema import CardError, build, deep_merge, set_path, spec, to_dict

RUN_KINDS = ('resilience', 'robustness', 'both')
PLANNING_LATENCIES = ('none', 'measured', 'fixed')  # run.planning_latency (the lockstep's)
TRIGGERS = ('none', 'arrival', 'time')
ANCHORS = ('t0', 'absolute')
CAN_INTERFACES = ('', 'socketcan', 'udp_multicast', 'virtual')
NAME_RE = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_.-]*$')


_SUMO = SumoScenario()  # the SUMO scenario's defaults are spat_sim's, not repeated here


@dataclass(frozen=True)
class MajorGreen:
    min_s: float = spec(_SUMO.major_green.min_s, doc='minDur of the major green', unit='s', min=0.1, max=600)
    max_s: float = spec(_SUMO.major_green.max_s, doc='maxDur of the major green', unit='s', min=0.1, max=600)


@dataclass(frozen=True)
class MinorGreen:
    min_s: float = spec(_SUMO.minor_green.min_s, doc="minDur of the ego's green", unit='s', min=0.1, max=600)
    max_s: float = spec(_SUMO.minor_green.max_s, doc="maxDur of the ego's green", unit='s', min=0.1, max=600)


@dataclass(frozen=True)
class SumoSignal:
    """scenario.signal.sumo: the actuated intersection with traffic (spat_sim.sumo)."""
    demand: dict[str, object] = spec(
        default_factory=lambda: dict(_SUMO.demand),
        doc='vehicles per hour per movement FROM-TO of the arms N/E/S/W (the ego drives '
            'W-E); the sweeps\' demand level is N-S + S-N')
    queue_vph: float = spec(0.0, doc="vehicles per hour on the ego's own movement (W-E): "
                            "the queue it meets; > 0 replaces demand's W-E entry (eco-sweep "
                            '--queue sets it)', unit='veh/h', min=0.0, max=3600.0)
    major_vph: float = spec(0.0, doc='the demand level: veh/h through the major road, both '
                            'directions; > 0 replaces the N-S and S-N entries of demand with '
                            'half each (eco-sweep --demand sets it)', unit='veh/h', min=0.0,
                            max=7200.0)
    major_lanes: int = spec(_SUMO.major_lanes, doc='lanes of the major (N-S) road each way', min=1, max=4)
    major_speed: float = spec(_SUMO.major_speed, doc='speed limit of the major road', unit='m/s',
                              min=1.0, max=40.0)
    minor_speed: float = spec(_SUMO.minor_speed, doc="speed limit of the ego's road", unit='m/s',
                              min=1.0, max=40.0)
    major_green: MajorGreen = spec(default_factory=MajorGreen,
                                   doc="the major green: the ego's red with the yellow and "
                                       'all-reds around it')
    minor_green: MinorGreen = spec(default_factory=MinorGreen, doc="the ego's green")
    all_red_s: float = spec(_SUMO.all_red_s, doc='all-red after each yellow', unit='s', min=0.0, max=10.0)
    max_gap_s: float = spec(_SUMO.max_gap_s, doc='a green is extended while the next vehicle is at most '
                            'this far behind (passing time)', unit='s', min=0.1, max=30.0)
    detector_gap_s: float = spec(_SUMO.detector_gap_s, doc='detectors sit this many seconds of travel ahead of '
                                 'each stop line', unit='s', min=0.1, max=30.0)
    step_s: float = spec(_SUMO.step_s, doc="SUMO's step", unit='s', min=0.01, max=1.0)
    warmup_s: float = spec(DEFAULT_WARMUP_S, doc='SUMO runs alone this long before the test starts '
                           '(traffic in steady state)', unit='s', min=0.0, max=3600.0)


@dataclass(frozen=True)
class SignalPlan:
    red_s: float = spec(34.8, doc='red duration of the approach', unit='s', min=0.1, max=600)
    green_s: float = spec(55.1, doc='green duration', unit='s', min=0.1, max=600)
    yellow_s: float = spec(3.2, doc='yellow duration', unit='s', min=0.0, max=60)
    anchor: str = spec('t0', doc='t0: red begins when the vehicle crosses s = 0; '
                       'absolute: the cycle starts at cycle_start', choices=ANCHORS)
    cycle_start: float = spec(0.0, doc='ROS time at which red begins (anchor: absolute)',
                              unit='s', min=0.0)
    source: str = spec('plan', doc='plan: the fixed-time plan above with the red extension; '
                       'sumo: the actuated intersection with traffic of scenario.signal.sumo '
                       '(make setup-sumo; the plan above is not used, yellow_s is)',
                       choices=SIGNAL_SOURCES)
    sumo: SumoSignal = spec(default_factory=SumoSignal, doc='the SUMO intersection '
                            '(source: sumo)')


@dataclass(frozen=True)
class RedExtension:
    seconds: float = spec(0.0, doc='actuated extension of the red in force at the trigger '
                          '(or the next red)', unit='s', min=0.0, max=30.0)
    trigger: str = spec('arrival', doc='when the extension is applied and revealed: none, '
                        'arrival (vehicle within distance of the stop line), time '
                        '(at t0 + time)', choices=TRIGGERS)
    distance: float = spec(50.0, doc='arrival trigger: distance before the stop line',
                           unit='m', min=0.0, max=1000.0)
    time: float = spec(25.0, doc='time trigger: seconds after t0 (the anchor)', unit='s',
                       min=0.0)


@dataclass(frozen=True)
class V2XDegradation:
    period_s: float = spec(0.1, doc='SPaT publication period', unit='s', min=0.01, max=10.0)
    latency_s: float = spec(0.0, doc='delivery delay of each SPaT message', unit='s',
                            min=0.0, max=10.0)
    loss: float = spec(0.0, doc='probability that a SPaT message is dropped', min=0.0,
                       max=1.0)
    noise_s: float = spec(0.0, doc='std-dev of the noise on announced phase end times',
                          unit='s', min=0.0, max=10.0)
    latency_jitter_s: float = spec(0.0, doc='extra uniform [0, jitter] delay per message',
                                   unit='s', min=0.0, max=10.0)
    stale_after_s: float = spec(0.0, doc='SPaT stops being published this long after the '
                                'start (stale SPaT); 0 = never', unit='s', min=0.0, max=1e6)
    transport: str = spec('ros', doc='ros: spat_sim publishes /spat; etsi_spatem: the whole '
                          'V2X chain, spat_sim as an RSU sending ETSI SPATEM over UDP to '
                          'v2x_bridge_node, which publishes /spat (docs/V2X.md); j2735: the '
                          'same with J2735 MessageFrames (j2735_asn1)',
                          choices=V2X_TRANSPORTS)
    port: int = spec(DEFAULT_V2X_PORT, doc="the bridge's UDP port (transport etsi_spatem)",
                     min=1, max=65535)
    station_id: int = spec(RsuConfig.station_id, doc="the emulated RSU's ITS station id",
                           min=0, max=2 ** 32 - 1)
    clock_offset_s: float = spec(0.0, doc="the RSU's clock reads this much less than the "
                                 "vehicle's: a receiver clock that is off, which the bridge "
                                 'measures and corrects', unit='s', min=-60.0, max=60.0)
    clock_mode: str = spec('measured', doc='the bridge: measured (correct the measured clock '
                           'offset) or none (trust the vehicle clock)', choices=CLOCK_MODES)
    j2735_asn1: str = spec('', doc="transport j2735: SAE J2735's ASN.1 files, joined by ':' "
                           '(SAE licenses them; the bench cannot ship them)')
    bridge_params: dict[str, object] = spec(default_factory=dict, doc='extra '
                                            'v2x_bridge_node parameters (name: value)')


_LEAD = LeadScriptConfig()  # the script's defaults are spat_sim's, not repeated here


@dataclass(frozen=True)
class LeadScript:
    """scenario.lead.script: a scripted vehicle ahead (spat_sim.lead_script)."""
    appear_s: float = spec(_LEAD.appear_s, doc='the lead appears this long after t0 (the ego at s = 0)',
                           unit='s', min=0.0, max=3600.0)
    placement: str = spec(_LEAD.placement, doc='gap: gap_m ahead of the ego when it appears '
                          '(a cut-in); position: its rear at position_m (standing in a queue)',
                          choices=PLACEMENTS)
    gap_m: float = spec(_LEAD.gap_m, doc="its rear this far ahead of the ego's front "
                        '(placement gap)', unit='m', min=0.0, max=1000.0)
    gap_time_s: float = spec(_LEAD.gap_time_s, doc="plus this times the ego's speed "
                             '(placement gap: a cut-in at a time gap)', unit='s', min=0.0,
                             max=10.0)
    position_m: float = spec(_LEAD.position_m, doc='its rear here (placement position)',
                             unit='m', min=-1000.0, max=20000.0)
    speed: float = spec(_LEAD.speed, doc='its speed when it appears', unit='m/s', min=0.0,
                        max=70.0)
    speed_share: float = spec(_LEAD.speed_share, doc="plus this times the ego's speed then",
                              min=0.0, max=2.0)
    change1_s: float = spec(_LEAD.change1_s, doc='first speed change this long after t0 '
                            '(-1: none)', unit='s', min=-1.0, max=3600.0)
    change1_speed: float = spec(_LEAD.change1_speed, doc='... to this speed', unit='m/s',
                                min=0.0, max=70.0)
    change1_rate: float = spec(_LEAD.change1_rate, doc='... at this rate (4: hard braking)',
                               unit='m/s²', min=0.1, max=12.0)
    change2_s: float = spec(_LEAD.change2_s, doc='second speed change (-1: none)', unit='s',
                            min=-1.0, max=3600.0)
    change2_speed: float = spec(_LEAD.change2_speed, doc='... to this speed', unit='m/s',
                                min=0.0, max=70.0)
    change2_rate: float = spec(_LEAD.change2_rate, doc='... at this rate', unit='m/s²',
                               min=0.1, max=12.0)
    length: float = spec(_LEAD.length, doc="the lead's length", unit='m', min=0.5, max=30.0)


@dataclass(frozen=True)
class Lead:
    """scenario.lead: the vehicle ahead, published on /perception/lead (eco_common.lead)."""
    source: str = spec('none', doc='none: a free road; script: scenario.lead.script; sumo: '
                       'the nearest SUMO vehicle ahead (needs signal.source sumo and a '
                       'queue: signal.sumo.queue_vph)', choices=LEAD_SOURCES)
    period_s: float = spec(0.1, doc='publication period of /perception/lead', unit='s',
                           min=0.01, max=1.0)
    script: LeadScript = spec(default_factory=LeadScript, doc='the scripted lead '
                              '(source: script)')


@dataclass(frozen=True)
class Scenario:
    stop_line: float = spec(160.0, doc='stop-line position along the approach', unit='m',
                            min=1.0, max=20000.0)
    exit_distance: float = spec(30.0, doc='test ends when s >= stop_line + exit_distance',
                                unit='m', min=0.0, max=1000.0)
    signal: SignalPlan = spec(default_factory=SignalPlan, doc='signal plan')
    red_extension: RedExtension = spec(default_factory=RedExtension, doc='red extension')
    v2x: V2XDegradation = spec(default_factory=V2XDegradation, doc='V2X degradation')
    lead: Lead = spec(default_factory=Lead, doc='the vehicle ahead')
    spat_params: dict[str, object] = spec(default_factory=dict,
                                          doc='extra spat_sim_node parameters (name: value)')


@dataclass(frozen=True)
class Disturbance:
    """Internal disturbances applied by the simulated ECU's vehicle model."""
    actuator_delay_s: float = spec(0.0, doc='dead time added to both actuators (throttle and '
                                   'brake)', unit='s', min=0.0, max=2.0)
    actuator_lag_s: float = spec(0.0, doc="added to both actuators' first-order time "
                                 'constants (vehicle: 0.25 s powertrain, 0.15 s brake)',
                                 unit='s', min=0.0, max=5.0)
    gain_error: float = spec(0.0, doc='relative actuator gain error: the vehicle delivers '
                             '(1 + gain_error) x the request (-0.05 = 5 % weak)', min=-0.5,
                             max=0.5)
    speed_noise: float = spec(0.0, doc='std-dev of the noise on the reported speed',
                              unit='m/s', min=0.0, max=2.0)
    speed_bias: float = spec(0.0, doc='bias of the reported speed', unit='m/s', min=-2.0,
                             max=2.0)
    accel_noise: float = spec(0.0, doc='std-dev of the noise on the reported acceleration',
                              unit='m/s²', min=0.0, max=5.0)
    accel_bias: float = spec(0.0, doc='bias of the reported acceleration', unit='m/s²',
                             min=-2.0, max=2.0)
    report_jitter_s: float = spec(0.0, doc='each ECU report is delayed by U(0, jitter)',
                                  unit='s', min=0.0, max=0.1)
    grade_pct: float = spec(0.0, doc='road grade, positive uphill (rise/run x 100)',
                            unit='%', min=-20.0, max=20.0)


@dataclass(frozen=True)
class Vehicle:
    entry_speed: float = spec(5.0, doc='speed held until the eco controller engages',
                              unit='m/s', min=0.5, max=30.0)
    start_s: float = spec(-10.0, doc='position where the simulated vehicle starts', unit='m',
                          min=-500.0, max=0.0)
    disturbance: Disturbance = spec(default_factory=Disturbance, doc='internal disturbances')
    ecu_params: dict[str, object] = spec(default_factory=dict,
                                         doc='extra ECU-sim config keys (name: value)')
    bridge_params: dict[str, object] = spec(default_factory=dict,
                                            doc='extra dbw_bridge_node parameters')
    dbw_profile: str = spec('eco_dbw', doc="the vehicle's drive-by-wire CAN profile (entry "
                            'point in eco_bench.dbw_profiles): eco_dbw (the bench), pacmod3 '
                            '(AutonomouStuff PACMod 3); the tracker, the bridge and the ECU '
                            'sim all speak it')
    auth_key_file: str = spec('', doc='key file shared by the tracker, the bridge and the '
                              'ECU for authenticated commands (eco_dbw MAC); set: '
                              'authentication on with this key; empty: off, or a fresh '
                              'per-run key with can.authentication')


@dataclass(frozen=True)
class ExternalProcess:
    command: str = spec('', doc='with planner.plugin: external, the command line of the '
                        'planner that runs as its own ROS 2 process (split as a shell would, '
                        'run without one); eco-run and the launch file start, supervise and '
                        'stop it. Its plans on /planning/external/trajectory pass the plan '
                        'contract before the tracker sees them (docs/PLANNERS.md)')
    node: str = spec('external_planner', doc='its ROS node name: eco-run waits for it in '
                     'the graph before the vehicle starts')


@dataclass(frozen=True)
class Planner:
    plugin: str = spec('optimization', doc='planner plugin: any installed entry point of '
                       'eco_planner.planners (shipped: optimization, analytical, stop_and_go, '
                       'external for a planner process of its own; '
                       'eco-planner list)')
    params: dict[str, object] = spec(default_factory=dict,
                                     doc='eco_planner_node parameters (name: value)')
    plugin_params: dict[str, object] = spec(default_factory=dict,
                                            doc='parameters of the chosen plugin (name: '
                                                'value), checked against its declaration')
    plugins: dict[str, dict[str, object]] = spec(default_factory=dict,
                                      doc='parameters per plugin ({plugin: {name: value}}) for '
                                          'campaigns and sweeps over several planners: each '
                                          'planner gets its own table; plugin_params win for '
                                          'the chosen plugin')
    external: ExternalProcess = spec(default_factory=ExternalProcess,
                                     doc='an out-of-process planner')

    def chosen_plugin_params(self) -> dict[str, object]:
        """The chosen plugin's own parameters: its planner.plugins table, then
        planner.plugin_params over it."""
        return {**self.plugins.get(self.plugin, {}), **self.plugin_params}


@dataclass(frozen=True)
class Tracker:
    params: dict[str, object] = spec(default_factory=dict,
                                     doc='eco_tracker_node parameters (name: value)')


@dataclass(frozen=True)
class Can:
    interface: str = spec('', doc='CAN interface; empty = auto (vcan0 if present, else '
                          'UDP multicast)', choices=CAN_INTERFACES)
    channel: str = spec('', doc='CAN channel; empty = the interface default')
    authentication: bool = spec(False, doc='authenticated commands (eco_dbw MAC): eco-run '
                                'writes a fresh per-run key, mode 0600, to <run_dir>/'
                                'can_auth.key (or uses vehicle.auth_key_file) and gives its '
                                'path to the ECU sim, the tracker and the bridge. Off by '
                                'default: a real ECU must hold the same key, and without it '
                                'an attacker who continues the counter after the tracker '
                                'falls silent drives the car (docs/packages/dbw_can_bridge.md)')


@dataclass(frozen=True)
class Limits:
    time_s: float = spec(120.0, doc='test time limit, from readiness to the end', unit='s',
                         min=1.0, max=86400.0)
    ready_s: float = spec(60.0, doc='time allowed for all nodes to come up and the ECU to '
                          'become ACTIVE', unit='s', min=1.0, max=600.0)
    stop_s: float = spec(10.0, doc='grace per process between SIGINT and SIGTERM', unit='s',
                         min=0.5, max=120.0)
    end_on_exit: bool = spec(True, doc='end when the exit point is passed (false: run until '
                             'time_s, e.g. for soak tests)')


@dataclass(frozen=True)
class Run:
    kind: str = spec('resilience', doc='indicator to compute: resilience (G), robustness '
                     '(R) or both', choices=RUN_KINDS)
    seed: int = spec(1, doc='seed for every random draw (ECU noise, V2X loss/noise)', min=0,
                     max=2**31 - 1)
    limits: Limits = spec(default_factory=Limits, doc='limits')
    control_rt_priority: int = spec(10, doc='base SCHED_RR priority of the control path '
                                    '(tracker +2, ECU sim +1, bridge +0), so the 10-20 ms CAN '
                                    'loop keeps its period beside the planner and the recorder '
                                    'on a small machine; each process takes it after its '
                                    'imports; 0 = off. Falls back to control_nice without the '
                                    'privilege', min=0, max=49)
    control_nice: int = spec(-5, doc='niceness of the control path when real-time priority is '
                             'off or not permitted; 0 = as started; < 0 needs root', min=-20,
                             max=19)
    planning_latency: str = spec('none', doc='lockstep only (the full graph has the real one): '
                                 'when a plan takes effect. none: at its stamp, the node\'s '
                                 'deadline lifted (repeatable, the default); measured: after '
                                 'the plugin call\'s wall time, under the node\'s '
                                 'plan_deadline_ms as the node applies it (a slow planner '
                                 'falls back as in the car; not repeatable); fixed: after '
                                 'planning_latency_ms, under the same deadline (repeatable)',
                                 choices=PLANNING_LATENCIES)
    planning_latency_ms: float = spec(50.0, doc='the computation time charged per plan with '
                                      'planning_latency: fixed', unit='ms', min=0.0,
                                      max=10000.0)


@dataclass(frozen=True)
class Evaluation:
    w1: float = spec(1.0, doc='utility weight of the pass time', unit='1/s', min=0.0)
    w2: float = spec(1.0, doc='utility weight of the fuel', min=0.0)
    enabled: bool = spec(True, doc='run eco-eval after the test')


@dataclass(frozen=True)
class Recorder:
    compression: str = spec('zstd', doc='MCAP chunk compression', choices=('none', 'lz4',
                                                                          'zstd'))
    can_log: bool = spec(True, doc='write can.log (candump format)')
    params: dict[str, object] = spec(default_factory=dict,
                                     doc='extra eval_recorder_node parameters')


@dataclass(frozen=True)
class Output:
    dir: str = spec('', doc='parent of the run directory; empty = $ECO_RUNS_DIR or ./runs')
    run_dir: str = spec('', doc='exact run directory (set by resolve or a campaign)')


@dataclass(frozen=True)
class Card:
    name: str = spec(doc='card name, used in the run directory name')
    description: str = spec('', doc='free text')
    scenario: Scenario = spec(default_factory=Scenario, doc='scenario')
    vehicle: Vehicle = spec(default_factory=Vehicle, doc='vehicle')
    planner: Planner = spec(default_factory=Planner, doc='planner')
    tracker: Tracker = spec(default_factory=Tracker, doc='tracker')
    can: Can = spec(default_factory=Can, doc='CAN transport')
    run: Run = spec(default_factory=Run, doc='run')
    evaluation: Evaluation = spec(default_factory=Evaluation, doc='evaluation')
    recorder: Recorder = spec(default_factory=Recorder, doc='recorder')
    output: Output = spec(default_factory=Output, doc='output')

    def to_dict(self) -> dict:
        return to_dict(self)

    @property
    def exit_point(self) -> float:
        return self.scenario.stop_line + self.scenario.exit_distance


def _semantic_problems(card: Card) -> list[str]:
    """Checks that span several fields."""
    problems = []
    if not NAME_RE.match(card.name):
        problems.append(f'name: {card.name!r} must be letters, digits, "_", "-" or "." '
                        '(it names the run directory)')
    sc = card.scenario
    ext = sc.red_extension
    if ext.trigger == 'arrival' and ext.seconds > 0 and ext.distance >= sc.stop_line:
        problems.append(f'scenario.red_extension.distance: {ext.distance} m puts the trigger '
                        f'before the zone entry (stop line at {sc.stop_line} m)')
    if ext.trigger == 'none' and ext.seconds > 0:
        problems.append('scenario.red_extension.seconds: a red extension needs a trigger '
                        '(arrival or time), trigger is none')
    external = ext.seconds > 0 or sc.v2x.latency_s > 0 or sc.v2x.loss > 0 \
        or sc.v2x.noise_s > 0 or sc.v2x.stale_after_s > 0 or sc.v2x.latency_jitter_s > 0
    if card.run.kind == 'robustness' and external:
        problems.append('run.kind: robustness (R) measures internal disturbance only, but the '
                        'scenario has an external change (red extension or V2X degradation); '
                        'use kind resilience or both')
    if sc.signal.anchor == 'absolute' and sc.signal.cycle_start <= 0:
        problems.append('scenario.signal.cycle_start: anchor absolute needs the ROS time at '
                        'which the red begins (> 0)')
    problems.extend(_sumo_problems(card))
    problems.extend(_lead_problems(card))
    if card.can.channel and not card.can.interface:
        problems.append('can.channel: a channel needs can.interface as well')
    problems.extend(_profile_problems(card.vehicle, authenticated(card)))
    for table in ('params', 'plugin_params'):
        if 'planner' in getattr(card.planner, table):
            problems.append(f'planner.{table}.planner: choose the plugin with planner.plugin')
    problems.extend(_planner_problems(card.planner))
    problems.extend(_external_problems(card.planner))
    return problems


def _sumo_problems(card: Card) -> list[str]:
    """The SUMO scenario's own checks (movements, demand, min/max green) and what a SUMO
    signal cannot be combined with; one line each, before anything starts."""
    sig = card.scenario.signal
    if sig.source != 'sumo':
        return []
    import importlib.util

    from spat_sim.sumo.scenario import ScenarioError
    problems = []
    if importlib.util.find_spec('libsumo') is None:
        problems.append('scenario.signal.source: sumo needs SUMO, which is not installed '
                        '(make setup-sumo)')
    try:
        sumo_scenario_of(card)
    except ScenarioError as err:
        problems.append(str(err))
    if card.scenario.red_extension.seconds > 0:
        problems.append('scenario.red_extension.seconds: with signal.source sumo the red is '
                        "extended by SUMO's actuated controller, not by the card")
    return problems


def _lead_problems(card: Card) -> list[str]:
    sc = card.scenario
    if sc.lead.source == 'sumo' and sc.signal.source != 'sumo':
        return ['scenario.lead.source: sumo is a SUMO vehicle ahead; it needs '
                'scenario.signal.source: sumo']
    if sc.lead.source == 'sumo' and sc.signal.sumo.queue_vph <= 0 and \
            float(sc.signal.sumo.demand.get('W-E', 0) or 0) <= 0:
        return ["scenario.lead.source: sumo needs traffic on the ego's movement to follow "
                '(scenario.signal.sumo.queue_vph > 0)']
    return []


def sumo_scenario_of(card: Card):
    """The card's SUMO intersection (scenario.signal.sumo with the stop line, the yellow,
    the ego's entry and the run's seed); raises spat_sim's ScenarioError naming the key."""
    from spat_sim.sumo.scenario import GreenBounds, SumoScenario
    sc, sumo = card.scenario, card.scenario.signal.sumo
    scenario = SumoScenario(
        stop_line=sc.stop_line, start_s=card.vehicle.start_s, yellow_s=sc.signal.yellow_s,
        seed=card.run.seed, demand=dict(sumo.demand), major_lanes=sumo.major_lanes,
        major_speed=sumo.major_speed, minor_speed=sumo.minor_speed,
        major_green=GreenBounds(sumo.major_green.min_s, sumo.major_green.max_s),
        minor_green=GreenBounds(sumo.minor_green.min_s, sumo.minor_green.max_s),
        all_red_s=sumo.all_red_s, max_gap_s=sumo.max_gap_s,
        detector_gap_s=sumo.detector_gap_s, step_s=sumo.step_s)
    scenario = scenario.with_demand(sumo.major_vph) if sumo.major_vph > 0 else scenario
    return scenario.with_queue(sumo.queue_vph) if sumo.queue_vph > 0 else scenario


EXTERNAL_PLANNER = 'external'  # the plugin that takes its plans from another process


def _external_problems(planner: Planner) -> list[str]:
    command = planner.external.command.strip()
    if planner.plugin == EXTERNAL_PLANNER:
        if not command:
            return ['planner.external.command: planner.plugin external needs the command '
                    'that starts the planner process']
        try:
            program = shlex.split(command)[0]
        except ValueError as err:
            return [f'planner.external.command: {err}']
        if shutil.which(program) is None:
            return [f'planner.external.command: {program!r}: no such program (not a path to '
                    'an executable, nor on PATH)']
        if not re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*', planner.external.node):
            return [f'planner.external.node: {planner.external.node!r} is not a ROS node name']
    elif command:
        return [f'planner.external.command: only used with planner.plugin external (the card '
                f'runs {planner.plugin!r})']
    return []


def _planner_problems(planner: Planner) -> list[str]:
    """The plugin is installed, and every plugin parameter the card gives is one it
    declares, of its type and in its range (eco_planner_pkg.registry), before anything
    is started or written."""
    from eco_planner_pkg.registry import plugin_params_checked
    unknown = _unknown_planner(planner.plugin)
    problems = [f'planner.plugin: {unknown}'] if unknown else []
    if not unknown:  # an unknown plugin is one line, not one more per parameter
        plugin_params_checked(planner.plugin, planner.plugin_params,
                              'planner.plugin_params', problems)
    for name, table in sorted(planner.plugins.items()):  # the schema made each a table
        plugin_params_checked(name, table, f'planner.plugins.{name}', problems)
    return problems


def _unknown_planner(name: str) -> str:
    """'' for an installed planner plugin, else the registry's line with a suggestion."""
    from eco_planner_pkg.registry import UnknownPlannerError, planner_class
    try:
        planner_class(str(name))
    except UnknownPlannerError as err:
        return str(err)
    return ''


def planner_name_problems(names, path: str) -> list[str]:
    """One line per name that is no installed planner plugin, with a suggestion."""
    return [f'{path}[{i}]: {why}' for i, name in enumerate(names)
            if (why := _unknown_planner(name))]


def select_planner(data: dict, planner: str) -> dict:
    """A copy of card data that runs `planner`: what planner.plugin_params set for the
    card's own plugin moves to planner.plugins.<that plugin>, so a campaign or a sweep
    over several planners gives each only its own parameters."""
    data = copy.deepcopy(data)
    table = data.setdefault('planner', {})
    if not isinstance(table, dict):
        return data  # the card check names it
    base = table.get('plugin', Planner().plugin)
    own = table.get('plugin_params') or {}
    if base != planner and isinstance(own, dict) and own:
        plugins = table.setdefault('plugins', {})
        if isinstance(plugins, dict):
            base_table = plugins.get(base) if isinstance(plugins.get(base), dict) else {}
            plugins[base] = {**base_table, **own}
            table['plugin_params'] = {}
    table['plugin'] = planner
    return data


def authenticated(card: Card) -> bool:
    """Commands carry a MAC: can.authentication, or a key file given on the card."""
    return card.can.authentication or bool(card.vehicle.auth_key_file)


def _profile_problems(vehicle: Vehicle, authentication: bool) -> list[str]:
    from dbw_can_bridge.profiles import available_profiles, load_profile
    known = sorted(available_profiles())
    problems = []
    if vehicle.dbw_profile not in known:
        problems.append(f'vehicle.dbw_profile: unknown DBW profile {vehicle.dbw_profile!r}; '
                        f'available DBW profiles: {", ".join(known) or "(none)"}')
    elif authentication and not load_profile(vehicle.dbw_profile).supports_auth:
        problems.append(f'can.authentication: DBW profile {vehicle.dbw_profile!r} has no '
                        'authenticated commands (no MAC in its frames)')
    if vehicle.auth_key_file and not os.path.isfile(vehicle.auth_key_file):
        problems.append(f'vehicle.auth_key_file: {vehicle.auth_key_file}: no such file')
    return problems


def parse_card(data, source: str = '') -> Card:
    problems: list[str] = []
    card = build(Card, data, '', problems)
    if card is not None:
        problems.extend(_semantic_problems(card))
    if problems:
        raise CardError(problems, source)
    return card


def parse_value(text: str):
    """A `--set key=value` value as YAML (numbers, booleans, lists); else the string."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def apply_overrides(data: dict, overrides: dict | list[str] | None) -> dict:
    """Overrides are a nested/dotted mapping or `key.path=value` strings."""
    if not overrides:
        return data
    out = copy.deepcopy(data)
    items = []
    if isinstance(overrides, dict):
        items = list(overrides.items())
    else:
        for text in overrides:
            if '=' not in text:
                raise CardError([f'{text}: an override is key.path=value'])
            key, value = text.split('=', 1)
            items.append((key.strip(), parse_value(value)))
    for key, value in items:
        if isinstance(value, dict) and '.' not in key and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            set_path(out, key, value, Card)
    return out


def read_yaml(path: Path) -> dict:
    try:
        text = Path(path).read_text()
    except OSError as err:
        raise CardError([f'cannot read the card: {err.strerror}'], str(path)) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise CardError([f'not valid YAML: {err}'], str(path)) from None
    if data is None:
        raise CardError(['the file is empty'], str(path))
    if not isinstance(data, dict):
        raise CardError([f'the top level must be a mapping, got {type(data).__name__}'],
                        str(path))
    return data


def load_card(path: str | Path, overrides: dict | list[str] | None = None) -> Card:
    """Read, override and validate a card; raises CardError listing every problem."""
    data = read_yaml(Path(path))
    data.setdefault('name', Path(path).stem)
    return parse_card(apply_overrides(data, overrides), str(path))


def default_runs_dir(env=None) -> Path:
    env = os.environ if env is None else env
    return Path(env.get('ECO_RUNS_DIR') or 'runs')


def utc_stamp(now=None) -> str:
    import datetime as _dt
    now = now or _dt.datetime.now(_dt.UTC)
    return now.strftime('%Y%m%dT%H%M%SZ')


def resolve(card: Card, env=None, now=None) -> Card:
    """Fix what the machine decides: CAN transport, output and run directories."""
    from dbw_can_bridge.transport import resolve_transport

    env = os.environ if env is None else env
    transport = resolve_transport(card.can.interface, card.can.channel, env=env)
    out_dir = Path(card.output.dir) if card.output.dir else default_runs_dir(env)
    run_dir = Path(card.output.run_dir) if card.output.run_dir else \
        out_dir / f'{utc_stamp(now)}-{card.name}'
    return dataclasses.replace(
        card,
        # replace, not a new Can/Output: every other field of the section is kept
        can=dataclasses.replace(card.can, interface=transport.interface,
                                channel=transport.channel),
        output=dataclasses.replace(card.output, dir=str(out_dir.resolve()),
                                   run_dir=str(run_dir.resolve())))


def dump_card(card: Card, path: Path) -> None:
    header = ('# Test card as run: every value resolved (eco-run).\n'
              '# Re-run exactly with: eco-run card.yaml --set output.run_dir=\'\'\n')
    Path(path).write_text(header + yaml.safe_dump(card.to_dict(), sort_keys=False))


__all__ = ['Card', 'CardError', 'load_card', 'parse_card', 'resolve', 'dump_card',
           'apply_overrides', 'planner_name_problems', 'select_planner', 'RUN_KINDS']
