"""The one mapping from a test card to configuration: `node_params(card)`.

Every consumer of a card goes through here: eco-run and the launch file (nodeset.py writes
these values into the parameter files), the supervisor's red-light ground truth
(lifecycle.py builds the signal from `params['spat']`) and the lockstep simulator
(sim/lockstep.py builds every core from the same flat dicts through each package's
factory). So a card cannot mean one thing to the vehicle and another to the judge.

The result holds, per node, the *complete* flat parameter set: the package's installed
default config, then the values the card decides, then the card's free parameter tables.
A name in a free table that the node does not declare is a card error with the key path
and a suggestion, found before anything is created.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import yaml
from eco_common.formatting import did_you_mean
from eco_common.params import like_default
from eco_control_pkg.envelope import EnvelopeConfig
from eco_planner_pkg.plugin_api import PlannerLimits

from eco_bringup.card import Card, authenticated, sumo_scenario_of
from eco_bringup.schema import CardError

# node key -> (package, default config file, executable)
RECORDER, BRIDGE, SPAT, PLANNER, TRACKER, ECU = ('recorder', 'bridge', 'spat', 'planner',
                                                 'tracker', 'ecu')
V2X = 'v2x'  # v2x_bridge_node: only where scenario.v2x.transport is not ros


@dataclass(frozen=True)
class NodeDefaults:
    """Where a node's package keeps its default parameters."""
    package: str
    config: str
    executable: str


DEFAULTS = {
    RECORDER: NodeDefaults('eval_recorder', 'recorder.yaml', 'eval_recorder_node'),
    BRIDGE: NodeDefaults('dbw_can_bridge', 'dbw_bridge.yaml', 'dbw_bridge_node'),
    SPAT: NodeDefaults('spat_sim', 'spat_sim.yaml', 'spat_sim_node'),
    PLANNER: NodeDefaults('eco_planner_pkg', 'planner.yaml', 'eco_planner_node'),
    TRACKER: NodeDefaults('eco_control_pkg', 'tracker.yaml', 'eco_tracker_node'),
    ECU: NodeDefaults('dbw_can_bridge', 'ecu_sim.yaml', 'dbw_ecu_sim'),
    V2X: NodeDefaults('v2x_bridge', 'v2x_bridge.yaml', 'v2x_bridge_node'),
}
VEHICLE_DEFAULTS = NodeDefaults('dbw_can_bridge', 'vehicle_default.yaml', '')
# The reference bound of an actuated red extension (MUTCD): max_end must bound the extension.
REFERENCE_MAX_EXTENSION_S = 6.0
ALL_PARAMS_FILE = 'all.yaml'
RUN_KEY_FILE = 'can_auth.key'  # the per-run key of authenticated commands, in the run dir
TRIGGER_MODES = {'arrival': 'distance', 'time': 'time', 'none': 'none'}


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


def flatten(data: Mapping, prefix: str = '') -> dict:
    """{'a': {'b': 1}} -> {'a.b': 1}."""
    out: dict = {}
    for key, value in data.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


def nest(flat: Mapping) -> dict:
    """{'a.b': 1} -> {'a': {'b': 1}}."""
    out: dict = {}
    for name, value in flat.items():
        cur = out
        parts = name.split('.')
        for part in parts[:-1]:
            cur = cur.setdefault(part, {})
        cur[parts[-1]] = value
    return out


def _read_yaml(path: Path | None) -> dict:
    if path is None:
        return {}
    return yaml.safe_load(path.read_text()) or {}


def default_params(node: str) -> dict:
    """A node's flat defaults: a ROS params file (any node key, or /**), or the ECU sim's
    plain YAML. Empty when the package is not installed (nothing can then be checked)."""
    data = _read_yaml(config_path(DEFAULTS[node]))
    if node == ECU:
        return flatten(data)
    flat: dict = {}
    for block in data.values():
        if isinstance(block, dict) and isinstance(block.get('ros__parameters'), dict):
            flat.update(flatten(block['ros__parameters']))
    return flat


def planner_defaults(plugin: str) -> dict:
    """eco_planner_node's flat defaults for a run of `plugin`: its config file's, and the
    plugin's own declared parameters as '<plugin>.<name>' (a third-party plugin is in no
    shipped file). An uninstalled plugin adds nothing: the card check names it."""
    from eco_planner_pkg.registry import UnknownPlannerError, planner_class
    flat = default_params(PLANNER)
    try:
        cls = planner_class(plugin)
    except UnknownPlannerError:
        return flat
    for spec in cls.parameters:
        flat.setdefault(f'{plugin}.{spec.name}', spec.default)
    return flat


def vehicle_defaults() -> dict:
    return _read_yaml(config_path(VEHICLE_DEFAULTS))


# ---- what the card decides, per node ----------------------------------------------------

def _sumo(card: Card, run_dir: Path | None) -> dict:
    if card.scenario.signal.source != 'sumo':
        return {'source': 'plan'}
    from spat_sim.factory import sumo_flat
    return {'source': 'sumo', **sumo_flat(sumo_scenario_of(card), card.scenario.signal.sumo.warmup_s),
            'sumo_dir': str(run_dir / 'sumo') if run_dir is not None else ''}


def _lead(card: Card) -> dict:
    """scenario.lead as spat_sim_node's lead_* parameters (spat_sim.factory's mapping)."""
    from spat_sim.factory import LEAD_SCRIPT_FIELDS
    lead = card.scenario.lead
    flat = {'lead_source': lead.source, 'lead_period_s': lead.period_s}
    if lead.source == 'script':
        flat.update({key: getattr(lead.script, name)
                     for key, name in LEAD_SCRIPT_FIELDS.items()})
    return flat


def _spat(card: Card, run_dir: Path | None = None) -> dict:
    sc = card.scenario
    sig, ext, v2x = sc.signal, sc.red_extension, sc.v2x
    return {
        **_sumo(card, run_dir),
        **_lead(card),
        'stop_line': sc.stop_line,
        'red_s': sig.red_s,
        'green_s': sig.green_s,
        'yellow_s': sig.yellow_s,
        'anchor': 'vehicle_entry' if sig.anchor == 't0' else 'absolute',
        'cycle_start': sig.cycle_start,
        'trigger_mode': TRIGGER_MODES[ext.trigger],
        'trigger_distance_m': ext.distance,
        'trigger_time_s': ext.time,
        'red_extension_s': ext.seconds,
        'max_extension_s': max(REFERENCE_MAX_EXTENSION_S, ext.seconds),
        'publish_period_s': v2x.period_s,
        'latency_s': v2x.latency_s,
        'latency_jitter_s': v2x.latency_jitter_s,
        'loss_probability': v2x.loss,
        'likely_end_noise_s': v2x.noise_s,
        'stale_after_s': v2x.stale_after_s,
        'seed': card.run.seed,
        'v2x_transport': v2x.transport,
        'rsu_port': v2x.port,
        'rsu_station_id': v2x.station_id,
        'rsu_clock_offset_s': v2x.clock_offset_s,
        'rsu_j2735_asn1': j2735_files(card),
    }


def j2735_files(card: Card) -> list[str]:
    """scenario.v2x.j2735_asn1 (paths joined by ':') as the nodes' list parameter ([''] when
    empty: a ROS string array parameter cannot be declared empty)."""
    return [f for f in card.scenario.v2x.j2735_asn1.split(':') if f] or ['']


def uses_v2x_bridge(card: Card) -> bool:
    """The card's SPaT goes spat_sim -> UDP -> v2x_bridge_node -> /spat."""
    return card.scenario.v2x.transport != 'ros'


def _v2x(card: Card, spat: Mapping) -> dict:
    """v2x_bridge_node's parameters: it takes the intersection and the signal group the
    emulator sends (spat_sim's, after the card's scenario.spat_params), and the card's stop
    line, which SPATEM does not carry."""
    v2x = card.scenario.v2x
    return {'port': v2x.port, 'format': v2x.transport, 'stop_line': card.scenario.stop_line,
            'intersection_id': spat['intersection_id'], 'group_ids': [spat['group_id']],
            'clock_mode': v2x.clock_mode, 'j2735_asn1': j2735_files(card)}


def _can(card: Card) -> dict:
    return {'can_interface': card.can.interface, 'can_channel': card.can.channel}


def _planner(card: Card) -> dict:
    return {'planner': card.planner.plugin, 'stop_line': card.scenario.stop_line,
            'exit_s': card.exit_point}


def auth_key_path(card: Card, run_dir: Path) -> str:
    """The key file of authenticated commands ('' = off): the card's own key file, else the
    per-run key in the run directory (`create_run_key` writes it before the nodes start)."""
    if card.vehicle.auth_key_file:
        return card.vehicle.auth_key_file
    return str(Path(run_dir) / RUN_KEY_FILE) if authenticated(card) else ''


def create_run_key(card: Card, run_dir: Path) -> Path | None:
    """Write the fresh per-run key the card asks for (mode 0600, never an existing file);
    None when the card uses no per-run key. Only the path goes to the nodes, never the key."""
    if not authenticated(card) or card.vehicle.auth_key_file:
        return None
    from dbw_can_bridge.codec import create_auth_key_file
    return create_auth_key_file(Path(run_dir) / RUN_KEY_FILE)


def _dbw(card: Card, run_dir: Path) -> dict:
    """What every DBW speaker (tracker, bridge, ECU sim) shares: CAN, the profile and the
    key of authenticated commands (all three send or check commands)."""
    return {**_can(card), 'dbw_profile': card.vehicle.dbw_profile,
            'auth_key_file': auth_key_path(card, run_dir)}


def _bridge(card: Card, run_dir: Path) -> dict:
    # profiles without a position report (pacmod3) integrate speed from the start point
    return {**_dbw(card, run_dir), 'start_position_m': card.vehicle.start_s}


def _tracker(card: Card, run_dir: Path) -> dict:
    return {**_dbw(card, run_dir), 'entry_speed': card.vehicle.entry_speed,
            'stop_line': card.scenario.stop_line}


def _recorder(card: Card, run_dir: Path) -> dict:
    return {'output_dir': str(run_dir), 'compression': card.recorder.compression,
            'can_log': card.recorder.can_log,
            'card_file': str(run_dir / 'card.yaml'),
            'parameters_file': str(run_dir / 'params' / ALL_PARAMS_FILE), **_can(card)}


def _ecu(card: Card, vehicle: Mapping, run_dir: Path) -> dict:
    """dbw_ecu_sim config keys (section.key). The card's lag is *added* to the vehicle's own
    actuator time constants (the sim's throttle_tau_s / brake_tau_s replace them), so a
    card reads the same on any vehicle."""
    d = card.vehicle.disturbance
    out = {
        **_dbw(card, run_dir),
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
    return out


def merge_checked(defaults: dict, mapped: dict, tables: list[tuple[dict, str, str]], exe: str,
                  problems: list[str]) -> dict:
    """Defaults, then the card's mapped values, then its free tables; names must exist.

    With no defaults found (package not installed yet) the names cannot be checked; the
    node itself then rejects unknown or bad values at start-up.
    """
    merged = dict(defaults)
    for name, value in mapped.items():
        if defaults and name not in defaults:
            problems.append(f'{exe} does not declare {name!r}, which the card sets: the '
                            'installed package and eco_bringup disagree (rebuild, or update '
                            'eco_bringup/node_params.py)')
            continue
        merged[name] = value
    for free, free_path, prefix in tables:
        for key, value in free.items():
            name = prefix + key
            if defaults and name not in defaults:
                problems.append(f'{free_path}.{key}: not a parameter of {exe}'
                                f'{did_you_mean(name, defaults)}')
                continue
            typed, problem = like_default(value, defaults.get(name))
            if problem:
                problems.append(f'{free_path}.{key} = {value!r}: {problem}')
                continue
            merged[name] = typed
    return merged


def vehicle_overrides(card: Card) -> dict:
    """Changes to the vehicle model the card makes (the road grade is the vehicle model's)."""
    grade = card.vehicle.disturbance.grade_pct
    return {'grade_pct': grade} if grade != 0.0 else {}


def node_params(card: Card, run_dir: str | Path | None = None) -> dict[str, dict]:
    """{node: complete flat parameters} for recorder, bridge, spat, planner, tracker, ecu,
    and v2x (the V2X bridge) where the card sends its SPaT through it.

    Raises CardError listing every name a free table sets that its node does not declare.
    `run_dir` (default: the card's output.run_dir) matters to the recorder and, with
    can.authentication, to the per-run key's path.
    """
    given = run_dir if run_dir is not None else card.output.run_dir
    run_dir = Path(given or '.')
    plugin = card.planner.plugin
    vehicle = vehicle_defaults()
    mapped = {
        RECORDER: (_recorder(card, run_dir), [(card.recorder.params, 'recorder.params', '')]),
        BRIDGE: (_bridge(card, run_dir), [(card.vehicle.bridge_params, 'vehicle.bridge_params',
                                           '')]),
        SPAT: (_spat(card, Path(given) if given else None),
               [(card.scenario.spat_params, 'scenario.spat_params', '')]),
        # the chosen plugin's own parameters, declared as '<plugin>.<name>'
        PLANNER: (_planner(card), [(card.planner.params, 'planner.params', ''),
                                   (card.planner.chosen_plugin_params(),
                                    'planner.plugin_params', plugin + '.')]),
        TRACKER: (_tracker(card, run_dir), [(card.tracker.params, 'tracker.params', '')]),
        ECU: (_ecu(card, vehicle, run_dir), [(card.vehicle.ecu_params, 'vehicle.ecu_params',
                                              '')]),
    }
    if uses_v2x_bridge(card):
        mapped[V2X] = ({}, [(card.scenario.v2x.bridge_params, 'scenario.v2x.bridge_params',
                             '')])
    problems: list[str] = []
    out = {node: merge_checked(planner_defaults(plugin) if node == PLANNER
                               else default_params(node), values, tables,
                               DEFAULTS[node].executable, problems)
           for node, (values, tables) in mapped.items()}
    if problems:
        raise CardError(problems)
    out[TRACKER].update(_envelope(card, vehicle, out[PLANNER], out[TRACKER]))
    if V2X in out:
        derived = _v2x(card, out[SPAT])
        out[V2X].update({k: v for k, v in derived.items()
                         if k not in card.scenario.v2x.bridge_params})
    return out


def actuator_response_s(card: Card, vehicle: Mapping) -> float:
    """The slower actuator's dead time plus lag, as the card runs the vehicle: its own time
    constants with the card's added delay and lag (as `_ecu` gives them to the sim)."""
    d = card.vehicle.disturbance
    own = max(vehicle.get('throttle_dead_time_s', 0.05) + vehicle.get('throttle_tau_s', 0.25),
              vehicle.get('brake_dead_time_s', 0.03) + vehicle.get('brake_tau_s', 0.15))
    return own + d.actuator_delay_s + d.actuator_lag_s


def _envelope(card: Card, vehicle: Mapping, planner: Mapping, tracker: Mapping) -> dict:
    """The tracker's safety envelope, calibrated to the planner and the vehicle (a value
    the card sets in tracker.params is kept):
    - v_max: the limit the planner plans under, by the planner's own rule (v_max <= 0:
      v_exp + 1);
    - guard_delay_s: the vehicle's actuator response (dead time + lag), so the stop-line
      guard keeps a stop before the line possible on the vehicle the card runs;
    - governor_time_s: at least that response, so the speed governor flattens the approach
      to v_max before the actuator can carry the vehicle past it.
    The tracker's feedback (delay_compensation_s) still knows none of this: a safety layer
    is calibrated to its vehicle's worst response, the controller under test is not."""
    response = actuator_response_s(card, vehicle)
    derived = {'v_max': float(PlannerLimits.from_params(planner).v_max),
               'guard_delay_s': round(response, 6),
               'governor_time_s': round(max(float(tracker.get(
                   'governor_time_s', EnvelopeConfig.governor_time_s)), response), 6)}
    return {k: v for k, v in derived.items() if k not in card.tracker.params}
