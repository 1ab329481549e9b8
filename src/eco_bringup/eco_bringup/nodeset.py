"""The processes of one run, generated from a resolved card.

eco-run and launch/eco_test.launch.py both call `node_set`, so the two cannot start
different command lines. Each ROS node gets one generated parameter file in
<run_dir>/params/ holding what `node_params(card)` (node_params.py, the one card mapping)
gives it. Only names that exist in the package's defaults are accepted, so a typo in a card
fails before anything starts.
"""
from __future__ import annotations

import shlex
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from eco_common.realtime import scheduling_env

from eco_bringup.card import EXTERNAL_PLANNER, Card
from eco_bringup.node_params import (
    ALL_PARAMS_FILE,
    BRIDGE,
    DEFAULTS,
    ECU,
    PLANNER,
    RECORDER,
    SPAT,
    TRACKER,
    V2X,
    create_run_key,
    nest,
    node_params,
    uses_v2x_bridge,
    vehicle_defaults,
    vehicle_overrides,
)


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
    nice: int = 0                # scheduling niceness the process takes (0: inherited)
    rt_priority: int = 0         # SCHED_RR priority the process takes (0: normal scheduling)

    def launch_env(self) -> dict[str, str]:
        """The environment both front doors (eco-run, ros2 launch) start the process with.

        The process takes its scheduling itself, once its imports are done and before its
        first thread (eco_common.realtime): applied from outside, it came either too early
        (the interpreter's start-up at real-time priority) or too late (launch's
        ProcessStarted, after the middleware's threads).
        """
        return {**self.env, **scheduling_env(self.rt_priority, self.nice)}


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


class _QuotedStr(str):
    """A string value written quoted: ROS's parameter-file parser reads a plain nan, inf
    or true as a double or a bool, which a string parameter refuses (the node dies)."""


class _RosParamsDumper(yaml.SafeDumper):
    pass


_RosParamsDumper.add_representer(
    _QuotedStr, lambda dumper, text: dumper.represent_scalar('tag:yaml.org,2002:str', text,
                                                            style="'"))


def _quote_strings(value):
    if isinstance(value, dict):
        return {key: _quote_strings(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_quote_strings(item) for item in value]
    return _QuotedStr(value) if isinstance(value, str) else value


def write_ros_params(path: Path, flat: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    # '/**' applies to whatever name the node runs under (eco-run remaps it anyway).
    data = {'/**': {'ros__parameters': _quote_strings(nest(flat))}}
    path.write_text(yaml.dump(data, Dumper=_RosParamsDumper, sort_keys=True))


def child_env(card: Card, run_dir: Path) -> dict[str, str]:
    return {
        'ECO_CAN_INTERFACE': card.can.interface,
        'ECO_CAN_CHANNEL': card.can.channel,
        'ECO_RUN_DIR': str(run_dir),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'PYTHONUNBUFFERED': '1',
    }


# The processes on the 10-20 ms CAN loop (the ECU's 100 ms command timeout is the hard
# limit); the planner (100 ms cycle) and the recorder can wait. Each is a step above the
# card's control_rt_priority: the tracker, whose commands the ECU times out on, highest;
# the ECU sim (the vehicle, a separate computer in a car) next; the bridge, whose odometry
# the tracker can do without for a while (its timer keeps commanding), at the base. At
# one shared priority a busy one made another wait out a whole 100 ms round-robin slice.
CONTROL_PATH = {TRACKER: 2, ECU: 1, BRIDGE: 0}


def control_scheduling(card: Card, key: str) -> dict:
    """ProcessSpec scheduling fields of one process (normal scheduling off the path)."""
    if key not in CONTROL_PATH:
        return {}
    base = card.run.control_rt_priority
    return {'nice': card.run.control_nice,
            'rt_priority': base + CONTROL_PATH[key] if base > 0 else 0}


# (node key, ROS node name, stop order): the recorder starts first so the bag holds the whole
# graph from its first message, and stops last.
ROS_NODES = ((RECORDER, 'eval_recorder', 90), (BRIDGE, 'dbw_bridge', 30),
             (SPAT, 'spat_sim', 20), (PLANNER, 'eco_planner', 10), (TRACKER, 'eco_tracker', 0))
# the V2X bridge, where the card sends SPaT through it: it stops after the planner, so /spat
# never goes silent while the planner runs, and after spat_sim, its only sender, so no
# datagram arrives while it stops (at 15, before spat_sim, one did: its /v2x/raw was in the
# bag, the /spat it made was not, because rclpy's handler had shut the context down
# between the two publishes; test_replan_v2x's bag check caught it, 2026-12-25)
V2X_NODE = (V2X, 'v2x_bridge', 25)


def ros_nodes(card: Card) -> tuple[tuple[str, str, int], ...]:
    """(node key, ROS node name, stop order) of the card's ROS nodes, in start order."""
    return ROS_NODES + ((V2X_NODE,) if uses_v2x_bridge(card) else ())


def node_set(card: Card, run_dir: Path, write: bool = True) -> list[ProcessSpec]:
    """Processes in start order. Writes the parameter files under run_dir/params/.

    The card is mapped (and checked) before anything is written.
    """
    run_dir = Path(run_dir)
    params_dir = run_dir / 'params'
    params = node_params(card, run_dir)
    if write:
        run_dir.mkdir(parents=True, exist_ok=True)
        create_run_key(card, run_dir)  # before any node that reads it starts
    env = child_env(card, run_dir)
    ros_specs = []
    nodes = ros_nodes(card)
    for key, node_name, stop_order in nodes:
        defaults = DEFAULTS[key]
        params_file = params_dir / f'{key}.yaml'
        if write:
            write_ros_params(params_file, params[key])
        argv = (resolve_executable(defaults.package, defaults.executable), '--ros-args',
                '--params-file', str(params_file), '-r', f'__node:={node_name}')
        ros_specs.append(ProcessSpec(
            name=key, package=defaults.package, executable=defaults.executable,
            argv=argv, env=env, ready_check=ReadyCheck('ros_node', '/' + node_name),
            stop_order=stop_order, params_file=str(params_file),
            **control_scheduling(card, key)))

    ecu = dict(params[ECU])
    overrides = vehicle_overrides(card)
    if overrides:
        # The grade is a property of the road in the vehicle model: a copy of the vehicle
        # file with the card's changes.
        vehicle = vehicle_defaults()
        vehicle_file = params_dir / 'vehicle.yaml'
        ecu['vehicle'] = str(vehicle_file)
        if write:
            params_dir.mkdir(parents=True, exist_ok=True)
            vehicle_file.write_text(yaml.safe_dump(
                {**vehicle, 'name': f'{vehicle.get("name", "default")}-graded', **overrides},
                sort_keys=False))
    ecu_file = params_dir / 'ecu.yaml'
    if write:
        ecu_file.parent.mkdir(parents=True, exist_ok=True)
        ecu_file.write_text(yaml.safe_dump(nest(ecu), sort_keys=True))
        # The recorder stores this in the bag, so a bag alone says how every node ran.
        every_node = {node_name: nest(params[key]) for key, node_name, _ in nodes}
        every_node['dbw_ecu_sim'] = nest(ecu)
        (params_dir / ALL_PARAMS_FILE).write_text(yaml.safe_dump(every_node, sort_keys=True))
    ecu_package = DEFAULTS[ECU].package
    ecu_spec = ProcessSpec(
        name=ECU, package=ecu_package, executable=DEFAULTS[ECU].executable,
        argv=(resolve_executable(ecu_package, DEFAULTS[ECU].executable), '--config',
              str(ecu_file), '--interface', card.can.interface, '--channel', card.can.channel,
              '--seed', str(card.run.seed)),
        env=env, ready_check=ReadyCheck('ecu_reporting'), stop_order=40,
        params_file=str(ecu_file), start_stage=1, **control_scheduling(card, ECU))
    # --- the monitor that judges the test (eco_bringup.monitor): one process, so eco-run
    # and the launch file give the same verdict from the same code. It ends by itself with
    # the outcome, before the stop.
    monitor_spec = ProcessSpec(
        name=MONITOR, package='eco_bringup', executable='eco-monitor',
        argv=(resolve_executable('eco_bringup', 'eco-monitor'), '--run-dir', str(run_dir)),
        env=env, ready_check=ReadyCheck('ros_node', '/eco_run_monitor'), stop_order=5)
    external = external_planner_spec(card, env)
    return [ros_specs[0], ecu_spec, *ros_specs[1:], *external, monitor_spec]


MONITOR = 'monitor'  # the name of the monitor process in the node set
EXTERNAL = 'external_planner'  # the out-of-process planner's process (planner.plugin: external)


def external_planner_spec(card: Card, env: dict[str, str]) -> list[ProcessSpec]:
    """The planner process of a card with planner.plugin: external (none otherwise): started
    with the ROS nodes, waited for by its node name, stopped just after the tracker."""
    if card.planner.plugin != EXTERNAL_PLANNER:
        return []
    argv = tuple(shlex.split(card.planner.external.command))
    return [ProcessSpec(name=EXTERNAL, package='', executable=argv[0], argv=argv, env=env,
                        ready_check=ReadyCheck('ros_node', '/' + card.planner.external.node),
                        stop_order=12)]
