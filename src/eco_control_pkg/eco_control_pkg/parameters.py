"""The tracker's parameters: one ParamSpec table, and its conversion to the core's configs.

The spec defaults are the one place the values are written: config/tracker.yaml
(ros__parameters under eco_tracker_node) is generated from them (`eco-params --write`), so
a node started without the file behaves the same. A new tracker parameter is one more
ParamSpec in SPECS, then `eco-params --write`. `load_tracker_yaml` gives the ROS-free
harnesses the very same values.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from eco_common.lead_params import LEAD_INPUT_PARAMS, lead_input_from
from eco_common.params import ParamSpec
from eco_common.spat_codec import MAX_DOCUMENT_BYTES
from eco_common.spat_trust import DEFAULT_CLEAR_AFTER_S

from eco_control_pkg.controller import ControllerConfig, StopConfig, TrackerGains
from eco_control_pkg.envelope import EnvelopeConfig
from eco_control_pkg.gap import GapConfig
from eco_control_pkg.pedal_map import GradeProfile, PedalLimits
from eco_control_pkg.safety import SafetyLimits

NODE_NAME = 'eco_tracker_node'
PACKAGE = 'eco_control_pkg'


def _same_length_as(other: str):
    def check(value):  # the pair is checked together in grade_profile(); here only type
        if not isinstance(value, (list, tuple)):
            return f'must be a list (paired with {other})'
        return None
    return check


SPECS: tuple[ParamSpec, ...] = (
    # timing
    ParamSpec('control_rate_hz', 50.0, 'control loop and command frame rate (Hz)', 10.0, 100.0,
              read_only=True),
    ParamSpec('delay_compensation_s', 0.2,
              'reference taken at now + this; the state is predicted as far ahead with the '
              'commands still in the actuator pipe (s)', 0.0, 1.0, read_only=True),
    ParamSpec('command_on_state', True,
              'also compute and send right after a fresh vehicle state (lowest state age); '
              'the timer then only fills gaps'),
    ParamSpec('min_command_interval_s', 0.016,
              'never send pedal frames closer than this (s)', 0.005, 0.05),
    ParamSpec('command_fallback_periods', 2.0,
              'with command_on_state: the timer steps when no state-triggered step happened '
              'for this many control periods (a late state usually arrives first)', 1.0, 4.0),
    # gains
    ParamSpec('kff', 1.0, 'feed-forward gain on the planned acceleration', 0.0, 2.0),
    ParamSpec('kp_s', 0.8, 'position error gain ((m/s²)/m)', 0.0, 5.0),
    ParamSpec('kp_v', 1.5, 'speed error gain ((m/s²)/(m/s))', 0.0, 10.0),
    ParamSpec('ki_s', 0.05, 'position error integral gain ((m/s²)/(m·s))', 0.0, 2.0),
    ParamSpec('integral_limit', 0.5, 'clamp of the integral term (m/s²)', 0.0, 3.0),
    ParamSpec('integral_min_speed', 0.5,
              'no integration while both reference and vehicle are slower (m/s)', 0.0, 5.0),
    ParamSpec('hold_kp_v', 1.0, 'entry-speed hold P gain ((m/s²)/(m/s))', 0.0, 10.0),
    ParamSpec('a_min', -4.0, 'lowest acceleration command (m/s²)', -8.0, 0.0),
    ParamSpec('a_max', 2.0, 'highest acceleration command (m/s²)', 0.0, 5.0),
    # lifecycle
    ParamSpec('entry_speed', 5.0, 'speed held until s reaches engage_s (m/s)', 0.0, 30.0),
    ParamSpec('engage_s', 0.0, 'position from which the plans are followed (m)', -1000.0, 1000.0),
    # stop
    ParamSpec('standstill_speed', 0.1, 'the vehicle counts as stopped below this (m/s)', 0.0, 1.0),
    ParamSpec('stop_ref_speed', 0.1, 'the reference counts as stopped below this (m/s)', 0.0, 1.0),
    ParamSpec('go_ref_speed', 0.2, 'leave the standstill hold when the reference exceeds '
              'this speed (m/s)', 0.0, 2.0),
    ParamSpec('go_ref_accel', 0.1, '... or plans this acceleration (m/s²)', 0.0, 2.0),
    ParamSpec('hold_brake_decel', 1.5, 'brake held at standstill (m/s²)', 0.0, 8.0),
    ParamSpec('smooth_stop_speed', 0.5, 'on a planned stop below this speed: no throttle, at '
              'least smooth_stop_decel (m/s)', 0.0, 3.0),
    ParamSpec('smooth_stop_decel', 0.4, 'minimum decel in the last part of a stop (m/s²)',
              0.0, 3.0),
    # safety
    ParamSpec('plan_timeout_s', 0.5, 'a plan older than this triggers the emergency stop (s)',
              0.05, 10.0),
    ParamSpec('state_timeout_s', 0.2, 'a vehicle state older than this triggers the emergency '
              'stop (s)', 0.02, 5.0),
    ParamSpec('emergency_decel', 3.0, 'brake decel of the emergency stop (m/s²)', 0.5, 8.0),
    ParamSpec('tracking_error_limit_m', 3.0, '|s_ref − s| above this is an ERROR (m)', 0.1, 100.0),
    ParamSpec('stop_line', 160.0, 'stop-line position (m)', 0.0, 10000.0),
    ParamSpec('comfort_brake_decel', 3.0, 'a_brake_max_comfort of the overshoot prediction '
              '(m/s²)', 0.5, 8.0),
    ParamSpec('overshoot_tolerance_m', 0.5, 'predicted stop beyond the line by more than this '
              'on red is an ERROR (m)', 0.0, 10.0),
    # safety envelope (eco_control_pkg.envelope; eco-run derives v_max, guard_delay_s and
    # governor_time_s from the planner and the vehicle, node_params._envelope)
    ParamSpec('v_max', EnvelopeConfig.v_max, 'speed limit the speed governor holds (m/s; '
              "eco-run gives the planner's effective v_max)", 0.5, 70.0),
    ParamSpec('speed_margin', EnvelopeConfig.speed_margin, 'allowance above v_max a run is '
              'judged against (m/s)', 0.0, 5.0),
    ParamSpec('governor_time_s', EnvelopeConfig.governor_time_s, 'the governor approaches '
              'v_max no faster than over this time (s): the actuator response the delay '
              'model does not know', 0.1, 10.0),
    ParamSpec('guard_decel', EnvelopeConfig.guard_decel, 'stop-line guard: the braking '
              'envelope kept before the line while a red would meet the vehicle (m/s²)',
              0.5, 8.0),
    ParamSpec('guard_max_decel', EnvelopeConfig.guard_max_decel, 'stop-line guard: strongest '
              'braking it commands; needing more is the dilemma zone (m/s²)', 0.5, 8.0),
    ParamSpec('guard_margin_m', EnvelopeConfig.guard_margin_m, 'stop-line guard: stop this '
              'far before the line (m)', 0.0, 10.0),
    ParamSpec('guard_delay_s', EnvelopeConfig.guard_delay_s, 'stop-line guard: the actuator '
              'response time (dead time + lag) over which the vehicle keeps its measured '
              'acceleration (s)', 0.0, 5.0),
    ParamSpec('guard_green_margin_s', EnvelopeConfig.guard_green_margin_s, 'stop-line guard: '
              "the time envelope asks the vehicle to reach the line this long after the red's "
              'end (s)', 0.0, 5.0),
    # gap layer (eco_control_pkg.gap) and the lead it assumes (eco_common.lead.LeadInput)
    ParamSpec('gap_min_m', GapConfig.min_gap_m, 'gap layer: the gap to the vehicle ahead '
              'never given up, standing or moving (m)', 0.5, 20.0),
    ParamSpec('gap_time_s', GapConfig.time_gap_s, 'gap layer: the time gap its ACC law '
              'holds (s); above the judged floor, below the planned gap', 0.3, 5.0),
    ParamSpec('gap_k_gap', GapConfig.k_gap, 'gap layer: ACC gain on the gap error '
              '((m/s²)/m)', 0.01, 5.0),
    ParamSpec('gap_k_speed', GapConfig.k_speed, 'gap layer: ACC gain on the speed '
              'difference ((m/s²)/(m/s))', 0.0, 5.0),
    ParamSpec('gap_brake_decel', GapConfig.brake_decel, 'gap layer: the braking envelope '
              'kept behind the lead (m/s²)', 0.5, 8.0),
    ParamSpec('gap_max_decel', GapConfig.max_decel, 'gap layer: the strongest braking it '
              'commands (m/s²; the command is then clamped at a_min too)', 0.5, 8.0),
    ParamSpec('gap_lead_decel', GapConfig.lead_decel, 'gap layer: how hard the lead is '
              'assumed able to brake (m/s²)', 0.5, 12.0),
    *LEAD_INPUT_PARAMS,
    ParamSpec('signal_group_id', 0, 'SPaT signal group of the approach (0: the first)', 0, 255, read_only=True),
    ParamSpec('spat_max_bytes', MAX_DOCUMENT_BYTES, 'a /spat document larger than this '
              '(bytes, UTF-8) is rejected before parsing', 1024, 16 * 1024 * 1024,
              read_only=True),
    ParamSpec('spat_fault_hold', DEFAULT_CLEAR_AFTER_S, 'a SPaT trust fault (a second '
              'publisher, an inconsistent document) holds this long after its last evidence '
              '(s); shown in /control/status spat_trust', 0.1, 60.0, read_only=True),
    # pedal mapping
    ParamSpec('pedal_map', 'model', 'acceleration to pedals: inverse vehicle model or '
              'calibrated CSV maps', choices=('model', 'calibrated'), read_only=True),
    ParamSpec('vehicle', 'default', 'dbw_can_bridge vehicle parameter set of the inverse model', read_only=True),
    ParamSpec('throttle_map_csv', 'throttle_map_default.csv',
              'calibrated throttle map; a relative path is in the package config dir', read_only=True),
    ParamSpec('brake_map_csv', 'brake_map_default.csv',
              'calibrated brake map; a relative path is in the package config dir', read_only=True),
    ParamSpec('throttle_max_pct', 100.0, 'throttle command ceiling (%)', 0.0, 100.0, read_only=True),
    ParamSpec('brake_max_decel', 8.0, 'brake command ceiling (m/s²)', 0.0, 8.0, read_only=True),
    ParamSpec('throttle_rate_up', 60.0, 'throttle rise rate limit (%/s)', 1.0, 1000.0),
    ParamSpec('throttle_rate_down', 150.0, 'throttle fall rate limit (%/s)', 1.0, 1000.0),
    ParamSpec('brake_rate_up', 12.0, 'brake rise rate limit (m/s³)', 0.1, 100.0),
    ParamSpec('brake_rate_down', 15.0, 'brake fall rate limit (m/s³)', 0.1, 100.0),
    ParamSpec('to_brake_below', -0.08, 'hysteresis: go to the brake side below this net '
              'pedal demand (m/s²)', -2.0, 0.0),
    ParamSpec('to_throttle_above', 0.08, 'hysteresis: back to throttle above this (m/s²)',
              0.0, 2.0),
    ParamSpec('grade_compensation', False, 'add the grade of grade_profile to the feed-forward', read_only=True),
    ParamSpec('grade_profile_s', [0.0], 'grade profile positions (m)',
              check=_same_length_as('grade_profile_pct'), read_only=True),
    ParamSpec('grade_profile_pct', [0.0], 'grade in percent (+ uphill) at grade_profile_s',
              check=_same_length_as('grade_profile_s'), read_only=True),
    # I/O
    ParamSpec('can_interface', '', 'python-can interface ('' : ECO_CAN_INTERFACE, else vcan0 '
              'if present, else udp_multicast)', read_only=True),
    ParamSpec('can_channel', '', 'python-can channel ('' : the transport default)',
              read_only=True),
    ParamSpec('state_source', 'odom', "vehicle state from /vehicle/odom + /vehicle/accel "
              "('odom') or straight from the ECU's VEHICLE_STATE/ODOMETRY frames ('can')",
              choices=('odom', 'can'), read_only=True),
    ParamSpec('system_heartbeat', False, 'send SYSTEM_CMD REQUEST=NONE every period (only for '
              'an ECU with require_system_heartbeat; the ID is shared with /dbw/enable)',
              read_only=True),
    ParamSpec('system_cmd_period_s', 0.1, 'SYSTEM_CMD period (s)', 0.02, 0.2, read_only=True),
    ParamSpec('enable_retry_s', 1.0, 'time between enable attempts while READY (s)', 0.1, 10.0, read_only=True),
    ParamSpec('auto_enable', True, 'run the enable handshake on start-up', read_only=True),
    ParamSpec('dbw_profile', 'eco_dbw', "the vehicle's DBW profile (entry-point group "
              'eco_bench.dbw_profiles: eco_dbw, pacmod3, ...); it sets the command frames, '
              'their rate (control_rate_hz is capped at it) and the report frames',
              read_only=True),
    ParamSpec('auth_key_file', '', "shared key file of authenticated commands (eco_dbw MAC, "
              "the ECU's auth_key_file); '': off", read_only=True),
)

SPEC_BY_NAME = {s.name: s for s in SPECS}


def defaults() -> dict[str, Any]:
    return {s.name: s.default for s in SPECS}


def config_dir() -> Path:
    source = Path(__file__).resolve().parents[1] / 'config'
    if source.is_dir():
        return source
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(PACKAGE)) / 'config'


def default_yaml_path() -> Path:
    return config_dir() / 'tracker.yaml'


def load_tracker_yaml(path: str | Path | None = None) -> dict[str, Any]:
    """Values of tracker.yaml (defaults for anything it omits), validated by the specs."""
    path = Path(path) if path is not None else default_yaml_path()
    with open(path) as f:
        doc = yaml.safe_load(f) or {}
    raw = doc.get(NODE_NAME, {}).get('ros__parameters', {})
    unknown = sorted(set(raw) - set(SPEC_BY_NAME))
    if unknown:
        raise ValueError(f'{path}: unknown tracker parameters {unknown}')
    values = defaults()
    values.update(raw)
    problems = [f'{k}: {r}' for k, v in values.items() if (r := SPEC_BY_NAME[k].problem(v))]
    if problems:
        raise ValueError(f'{path}: ' + '; '.join(problems))
    return values


def resolve_config_file(name: str) -> Path:
    path = Path(name)
    return path if path.is_absolute() else config_dir() / path


def grade_profile(values: dict[str, Any]) -> GradeProfile | None:
    if not values['grade_compensation']:
        return None
    return GradeProfile(tuple(float(x) for x in values['grade_profile_s']),
                        tuple(float(x) for x in values['grade_profile_pct']))


def controller_config(values: dict[str, Any]) -> ControllerConfig:
    v = values
    return ControllerConfig(
        gains=TrackerGains(kff=v['kff'], kp_s=v['kp_s'], kp_v=v['kp_v'], ki_s=v['ki_s'],
                           integral_limit=v['integral_limit'],
                           integral_min_speed=v['integral_min_speed'], hold_kp_v=v['hold_kp_v']),
        pedals=PedalLimits(throttle_rate_up=v['throttle_rate_up'],
                           throttle_rate_down=v['throttle_rate_down'],
                           brake_rate_up=v['brake_rate_up'], brake_rate_down=v['brake_rate_down'],
                           to_brake_below=v['to_brake_below'],
                           to_throttle_above=v['to_throttle_above']),
        safety=SafetyLimits(plan_timeout_s=v['plan_timeout_s'],
                            state_timeout_s=v['state_timeout_s'],
                            tracking_error_limit_m=v['tracking_error_limit_m'],
                            stop_line=v['stop_line'],
                            comfort_brake_decel=v['comfort_brake_decel'],
                            overshoot_tolerance_m=v['overshoot_tolerance_m']),
        stop=StopConfig(standstill_speed=v['standstill_speed'],
                        stop_ref_speed=v['stop_ref_speed'], go_ref_speed=v['go_ref_speed'],
                        go_ref_accel=v['go_ref_accel'], hold_brake_decel=v['hold_brake_decel'],
                        smooth_stop_speed=v['smooth_stop_speed'],
                        smooth_stop_decel=v['smooth_stop_decel']),
        envelope=EnvelopeConfig(v_max=v['v_max'], speed_margin=v['speed_margin'],
                                governor_time_s=v['governor_time_s'],
                                stop_line=v['stop_line'], guard_decel=v['guard_decel'],
                                guard_max_decel=v['guard_max_decel'],
                                guard_margin_m=v['guard_margin_m'],
                                guard_delay_s=v['guard_delay_s'],
                                guard_green_margin_s=v['guard_green_margin_s']),
        gap=GapConfig(min_gap_m=v['gap_min_m'], time_gap_s=v['gap_time_s'],
                      k_gap=v['gap_k_gap'], k_speed=v['gap_k_speed'],
                      brake_decel=v['gap_brake_decel'], max_decel=v['gap_max_decel'],
                      lead_decel=v['gap_lead_decel']),
        control_period_s=1.0 / v['control_rate_hz'],
        delay_compensation_s=v['delay_compensation_s'],
        a_min=v['a_min'], a_max=v['a_max'],
        entry_speed=v['entry_speed'], engage_s=v['engage_s'],
        emergency_decel=v['emergency_decel'],
    )


def make_pedal_map(values: dict[str, Any]):
    """The configured acceleration-to-pedal map (inverse model or calibrated CSV maps)."""
    from eco_control_pkg.pedal_map import CalibratedPedalMap, ModelPedalMap

    grade = grade_profile(values)
    if values['pedal_map'] == 'calibrated':
        return CalibratedPedalMap.from_files(
            resolve_config_file(values['throttle_map_csv']),
            resolve_config_file(values['brake_map_csv']), grade=grade,
            throttle_max_pct=values['throttle_max_pct'],
            brake_max_decel=values['brake_max_decel'])
    from dbw_can_bridge.vehicle_model import load_vehicle_params
    return ModelPedalMap(load_vehicle_params(values['vehicle']), grade=grade,
                         throttle_max_pct=values['throttle_max_pct'],
                         brake_max_decel=values['brake_max_decel'])


def make_controller(values: dict[str, Any]):
    from eco_control_pkg.controller import LongitudinalController
    return LongitudinalController(controller_config(values), make_pedal_map(values))


def make_tracker_core(values: dict[str, Any], codec=None):
    """The TrackerCore eco_tracker_node runs, from its (validated) parameter values.

    The node and the lockstep simulator both build the tracker here, so the controller,
    command frames, handshake and signal group cannot differ between them.
    """
    from dbw_can_bridge.codec import load_auth_key
    from dbw_can_bridge.profiles import load_profile

    from eco_control_pkg.frames import CommandFrames
    from eco_control_pkg.handshake import EnableHandshake
    from eco_control_pkg.tracker import TrackerCore

    profile = load_profile(values['dbw_profile'])
    if codec is None:
        key = load_auth_key(values['auth_key_file']) if values['auth_key_file'] else None
        codec = profile.codec(key)
    return TrackerCore(
        make_controller(profile_values(values)), CommandFrames(codec, profile),
        EnableHandshake(auto_enable=values['auto_enable'],
                        system_period_s=values['system_cmd_period_s'],
                        enable_retry_s=values['enable_retry_s'],
                        heartbeat=values['system_heartbeat']),
        signal_group_id=values['signal_group_id'] or None,
        spat_fault_hold=values['spat_fault_hold'],
        leads=lead_input_from(values))


def profile_values(values: dict[str, Any]) -> dict[str, Any]:
    """The values with control_rate_hz capped at the DBW profile's command rate (pacmod3:
    30 Hz, faster frames may not all be processed); the node's timer and the lockstep
    simulator's clock use the same capped rate."""
    from dbw_can_bridge.profiles import load_profile

    rate = 1.0 / load_profile(values['dbw_profile']).command_period_s
    if values['control_rate_hz'] <= rate + 1e-9:
        return values
    return {**values, 'control_rate_hz': rate}
