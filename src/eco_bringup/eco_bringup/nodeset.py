"""The processes of one run, generated from a resolved card.

eco-run and launch/eco_test.launch.py both call `node_set`, so the two cannot start
different command lines. Each ROS node gets one generated parameter file in
<run_dir>/params/: the package's default config merged with the values the card maps
onto it and the card's free parameter tables. Only names that exist in the package's
defaults are accepted, so a typo in a card fails before anything starts.
"""
from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from eco_bringup.card import Card
from eco_bringup.schema import CardError


@dataclass(frozen=True)
class ReadyCheck:
    """What eco-run waits for: a ROS node name in the graph, or the ECU seen on CAN."""
    kind: str          # 'ros_node' | 'ecu_reporting'
    value: str = ''

    def describe(self) -> str:
        if self.kind == 'ros_node':
            return f'node {self.value} in the ROS graph'
        return 'ECU state reported on /dbw/status'


@dataclass(frozen=True)
class ProcessSpec:
    name: str                    # short name, also the log file name
    package: str
    executable: str
    argv: tuple[str, ...]
    env: dict[str, str] = field(default_factory=dict)   # added to the inherited environment
    ready_check: ReadyCheck = ReadyCheck('ros_node')
    stop_order: int = 0          # lower stops first; the recorder is highest
    params_file: str = ''
    # 0: started at once; 1: started when every stage-0 process is ready. The ECU sim (the
    # vehicle) is stage 1: by the time it reports, every ROS node has discovered the others,
    # so state, plans and commands flow from its first frame, and the vehicle cannot move
    # (the tracker engages the ECU at once) before the recorder records the whole graph.
    start_stage: int = 0
    nice: int = 0                # scheduling niceness applied at start (0: inherited)
    rt_priority: int = 0         # SCHED_RR priority applied at start (0: normal scheduling)


@dataclass(frozen=True)
class NodeDefaults:
    """Where a package keeps its default parameters."""
    package: str
    config: str


SPAT = NodeDefaults('spat_sim', 'spat_sim.yaml')
ECU = NodeDefaults('dbw_can_bridge', 'ecu_sim.yaml')
BRIDGE = NodeDefaults('dbw_can_bridge', 'dbw_bridge.yaml')
PLANNER = NodeDefaults('eco_planner_pkg', 'planner.yaml')
TRACKER = NodeDefaults('eco_control_pkg', 'tracker.yaml')
RECORDER = NodeDefaults('eval_recorder', 'recorder.yaml')


def package_share(package: str) -> Path | None:
    """The installed share directory, else the source tree (an un-built checkout)."""
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
        try:
            return Path(get_package_share_directory(package))
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    src = Path(__file__).resolve().parents[2] / package
    return src if src.is_dir() else None


def config_path(defaults: NodeDefaults) -> Path | None:
    """The installed config file, else the one in the source tree beside this package."""
    candidates = []
    share = package_share(defaults.package)
    if share is not None:
        candidates.append(share / 'config' / defaults.config)
    candidates.append(Path(__file__).resolve().parents[2] / defaults.package / 'config'
                      / defaults.config)
    return next((c for c in candidates if c.is_file()), None)


def _flatten(prefix: str, data: dict, out: dict) -> None:
    for key, value in data.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, dict):
            _flatten(name, value, out)
        else:
            out[name] = value


def ros_defaults(defaults: NodeDefaults) -> dict:
    """Flat {name: value} from a package's ROS params file (any node key, or /**)."""
    path = config_path(defaults)
    if path is None:
        return {}
    data = yaml.safe_load(path.read_text()) or {}
    flat: dict = {}
    for node_block in data.values():
        if isinstance(node_block, dict) and isinstance(node_block.get('ros__parameters'),
                                                       dict):
            _flatten('', node_block['ros__parameters'], flat)
    return flat


def plain_defaults(defaults: NodeDefaults) -> dict:
    """A plain (non-ROS) YAML config as a nested dict, e.g. the ECU simulator's."""
    path = config_path(defaults)
    if path is None:
        return {}
    return yaml.safe_load(path.read_text()) or {}


def resolve_executable(package: str, executable: str) -> str:
    """install/<pkg>/lib/<pkg>/<exe> (what `ros2 run` starts), else PATH, else the bare name."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
        try:
            candidate = Path(get_package_prefix(package)) / 'lib' / package / executable
            if candidate.is_file():
                return str(candidate)
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return shutil.which(executable) or executable


# ---- card -> node parameters ---------------------------------------------------------
# Each mapper returns {parameter name: value} for the values the card decides.

def spat_params(card: Card) -> dict:
    sc = card.scenario
    sig, ext, v2x = sc.signal, sc.red_extension, sc.v2x
    return {
        'stop_line': sc.stop_line,
        'red_s': sig.red_s,
        'green_s': sig.green_s,
        'yellow_s': sig.yellow_s,
        'anchor': 'vehicle_entry' if sig.anchor == 't0' else 'absolute',
        'cycle_start': sig.cycle_start,
        'trigger_mode': {'arrival': 'distance', 'time': 'time', 'none': 'none'}[ext.trigger],
        'trigger_distance_m': ext.distance,
        'trigger_time_s': ext.time,
        'red_extension_s': ext.seconds,
        # max_end must bound the extension; the reference bound is the MUTCD 6 s.
        'max_extension_s': max(6.0, ext.seconds),
        'publish_period_s': v2x.period_s,
        'latency_s': v2x.latency_s,
        'latency_jitter_s': v2x.latency_jitter_s,
        'loss_probability': v2x.loss,
        'likely_end_noise_s': v2x.noise_s,
        'stale_after_s': v2x.stale_after_s,
        'seed': card.run.seed,
    }


def bridge_params(card: Card) -> dict:
    return {'can_interface': card.can.interface, 'can_channel': card.can.channel}


def planner_params(card: Card) -> dict:
    out = {'planner': card.planner.plugin, 'stop_line': card.scenario.stop_line,
           'exit_s': card.exit_point}
    out.update({f'{card.planner.plugin}.{k}': v for k, v in card.planner.plugin_params.items()})
    return out


def tracker_params(card: Card) -> dict:
    return {'can_interface': card.can.interface, 'can_channel': card.can.channel,
            'entry_speed': card.vehicle.entry_speed, 'stop_line': card.scenario.stop_line}


ALL_PARAMS_FILE = 'all.yaml'


def recorder_params(card: Card, run_dir: Path) -> dict:
    return {'output_dir': str(run_dir), 'compression': card.recorder.compression,
            'can_log': card.recorder.can_log,
            'card_file': str(run_dir / 'card.yaml'),
            'parameters_file': str(run_dir / 'params' / ALL_PARAMS_FILE),
            'can_interface': card.can.interface, 'can_channel': card.can.channel}


VEHICLE = NodeDefaults('dbw_can_bridge', 'vehicle_default.yaml')


def ecu_config(card: Card, vehicle: dict, vehicle_file: str) -> dict:
    """Flat dbw_ecu_sim config keys (section.key) the card decides.

    The card's lag is *added* to the vehicle's own actuator time constants (the ECU sim's
    throttle_tau_s / brake_tau_s replace them), so a card reads the same on any vehicle.
    """
    d = card.vehicle.disturbance
    out = {
        'can_interface': card.can.interface,
        'can_channel': card.can.channel,
        'ecu.s0': card.vehicle.start_s,
        'ecu.v0': card.vehicle.entry_speed,
        'disturbances.extra_delay_s': d.actuator_delay_s,
        'disturbances.gain_error': d.gain_error,
        'disturbances.speed_noise_std': d.speed_noise,
        'disturbances.speed_bias': d.speed_bias,
        'disturbances.accel_noise_std': d.accel_noise,
        'disturbances.accel_bias': d.accel_bias,
        'disturbances.report_jitter_s': d.report_jitter_s,
        'disturbances.seed': card.run.seed,
    }
    if d.actuator_lag_s > 0:
        out['disturbances.throttle_tau_s'] = vehicle.get('throttle_tau_s', 0.25) + \
            d.actuator_lag_s
        out['disturbances.brake_tau_s'] = vehicle.get('brake_tau_s', 0.15) + d.actuator_lag_s
    if vehicle_file:
        out['vehicle'] = vehicle_file
    return out


def merge_checked(defaults: dict, mapped: dict, free: dict, free_path: str,
                  exe: str, problems: list[str]) -> dict:
    """Defaults, then the card's mapped values, then its free table; names must exist.

    With no defaults found (package not installed yet) the names cannot be checked; the
    node itself then rejects unknown or bad values at start-up.
    """
    merged = dict(defaults)
    for name, value in mapped.items():
        if defaults and name not in defaults:
            problems.append(f'{exe} does not declare {name!r}, which the card sets: the '
                            'installed package and eco_bringup disagree (rebuild, or update '
                            'eco_bringup/nodeset.py)')
            continue
        merged[name] = value
    for name, value in free.items():
        if defaults and name not in defaults:
            close = [k for k in defaults if k.split('.')[-1] == name.split('.')[-1]]
            hint = f' (did you mean {", ".join(close)}?)' if close else ''
            problems.append(f'{free_path}.{name}: not a parameter of {exe}{hint}')
            continue
        merged[name] = value
    return merged


def _nest(flat: dict) -> dict:
    out: dict = {}
    for name, value in flat.items():
        cur = out
        parts = name.split('.')
        for part in parts[:-1]:
            cur = cur.setdefault(part, {})
        cur[parts[-1]] = value
    return out


def write_ros_params(path: Path, flat: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    # '/**' applies to whatever name the node runs under (eco-run remaps it anyway).
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': _nest(flat)}}, sort_keys=True))


def child_env(card: Card, run_dir: Path) -> dict[str, str]:
    return {
        'ECO_CAN_INTERFACE': card.can.interface,
        'ECO_CAN_CHANNEL': card.can.channel,
        'ECO_RUN_DIR': str(run_dir),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'PYTHONUNBUFFERED': '1',
    }


# The processes on the 10-20 ms CAN loop (the ECU's 100 ms command timeout is the hard
# limit); the planner (100 ms cycle) and the recorder can wait.
CONTROL_PATH = ('ecu', 'bridge', 'tracker')


@dataclass(frozen=True)
class _RosNode:
    name: str
    node_name: str
    defaults: NodeDefaults
    executable: str
    mapped: Callable[[], dict]
    free: dict
    free_path: str
    stop_order: int


def node_set(card: Card, run_dir: Path, write: bool = True) -> list[ProcessSpec]:
    """Processes in start order. Writes the parameter files under run_dir/params/."""
    run_dir = Path(run_dir)
    params_dir = run_dir / 'params'
    env = child_env(card, run_dir)
    problems: list[str] = []
    specs: list[ProcessSpec] = []

    # The recorder starts first so the bag holds the whole graph from its first message;
    # the ECU sim is listed after it but starts last (start_stage 1).
    ros_nodes = [
        _RosNode('recorder', 'eval_recorder', RECORDER, 'eval_recorder_node',
                 lambda: recorder_params(card, run_dir), card.recorder.params,
                 'recorder.params', 90),
        _RosNode('bridge', 'dbw_bridge', BRIDGE, 'dbw_bridge_node',
                 lambda: bridge_params(card), card.vehicle.bridge_params,
                 'vehicle.bridge_params', 30),
        _RosNode('spat', 'spat_sim', SPAT, 'spat_sim_node', lambda: spat_params(card),
                 card.scenario.spat_params, 'scenario.spat_params', 20),
        _RosNode('planner', 'eco_planner', PLANNER, 'eco_planner_node',
                 lambda: planner_params(card),
                 {**card.planner.params, **{f'{card.planner.plugin}.{k}': v for k, v in
                                            card.planner.plugin_params.items()}},
                 'planner.params', 10),
        _RosNode('tracker', 'eco_tracker', TRACKER, 'eco_tracker_node',
                 lambda: tracker_params(card), card.tracker.params, 'tracker.params', 0),
    ]
    ros_specs = []
    every_node: dict = {}
    for node in ros_nodes:
        flat = merge_checked(ros_defaults(node.defaults), node.mapped(), node.free,
                             node.free_path, node.executable, problems)
        every_node[node.node_name] = _nest(flat)
        params_file = params_dir / f'{node.name}.yaml'
        if write:
            write_ros_params(params_file, flat)
        argv = (resolve_executable(node.defaults.package, node.executable), '--ros-args',
                '--params-file', str(params_file), '-r', f'__node:={node.node_name}')
        ros_specs.append(ProcessSpec(
            name=node.name, package=node.defaults.package, executable=node.executable,
            argv=argv, env=env, ready_check=ReadyCheck('ros_node', '/' + node.node_name),
            stop_order=node.stop_order, params_file=str(params_file),
            nice=card.run.control_nice if node.name in CONTROL_PATH else 0,
            rt_priority=card.run.control_rt_priority if node.name in CONTROL_PATH else 0))

    ecu_flat: dict = {}
    _flatten('', plain_defaults(ECU), ecu_flat)
    vehicle = plain_defaults(VEHICLE)
    vehicle_file = ''
    if card.vehicle.disturbance.grade_pct != 0.0:
        # The grade is a property of the road in the vehicle model: a copy of the vehicle
        # file with the card's grade.
        vehicle_file = str(params_dir / 'vehicle.yaml')
        if write:
            params_dir.mkdir(parents=True, exist_ok=True)
            Path(vehicle_file).write_text(yaml.safe_dump(
                {**vehicle, 'name': f'{vehicle.get("name", "default")}-graded',
                 'grade_pct': card.vehicle.disturbance.grade_pct}, sort_keys=False))
    ecu = merge_checked(ecu_flat, ecu_config(card, vehicle, vehicle_file),
                        card.vehicle.ecu_params, 'vehicle.ecu_params', 'dbw_ecu_sim', problems)
    ecu_file = params_dir / 'ecu.yaml'
    if write:
        ecu_file.parent.mkdir(parents=True, exist_ok=True)
        ecu_file.write_text(yaml.safe_dump(_nest(ecu), sort_keys=True))
    ecu_spec = ProcessSpec(
        name='ecu', package=ECU.package, executable='dbw_ecu_sim',
        argv=(resolve_executable(ECU.package, 'dbw_ecu_sim'), '--config', str(ecu_file),
              '--interface', card.can.interface, '--channel', card.can.channel,
              '--seed', str(card.run.seed)),
        env=env, ready_check=ReadyCheck('ecu_reporting'), stop_order=40,
        params_file=str(ecu_file), nice=card.run.control_nice,
        rt_priority=card.run.control_rt_priority, start_stage=1)
    if problems:
        raise CardError(problems)
    if write:
        # The recorder stores this in the bag, so a bag alone says how every node ran.
        every_node['dbw_ecu_sim'] = _nest(ecu)
        (params_dir / ALL_PARAMS_FILE).write_text(yaml.safe_dump(every_node, sort_keys=True))

    specs = [ros_specs[0], ecu_spec, *ros_specs[1:]]
    return specs


def launch_env(spec: ProcessSpec) -> dict[str, str]:
    """The full environment of a child: inherited, plus the spec's additions."""
    env = dict(os.environ)
    env.update(spec.env)
    return env
