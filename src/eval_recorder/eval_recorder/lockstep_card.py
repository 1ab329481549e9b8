"""Test-card sections (eco_bringup's schema) as a plain dict -> LockstepConfig.

eco_bringup sits above eval_recorder in the package DAG, so its Card dataclasses cannot be
imported here. This module accepts the same YAML sections and maps them onto the cores
exactly as eco_bringup.nodeset maps them onto the node parameters (same names, the same
seed everywhere, the card's actuator lag *added* to the vehicle's own). Defaults are those
of config/cards/default.yaml; a key this module does not know is an error, so a typo
cannot silently fall back to a default.
"""
from __future__ import annotations

import copy
from typing import Any

import yaml

# The default card (eco_bringup config/cards/default.yaml + the Card dataclass defaults),
# restricted to what changes a lockstep run. Free tables ({}) take any key.
DEFAULT_CARD: dict[str, Any] = {
    'name': 'lockstep',
    'description': '',
    'scenario': {
        'stop_line': 160.0,
        'exit_distance': 30.0,
        'signal': {'red_s': 34.8, 'green_s': 55.1, 'yellow_s': 3.2, 'anchor': 't0',
                   'cycle_start': 0.0},
        'red_extension': {'seconds': 0.0, 'trigger': 'arrival', 'distance': 50.0,
                          'time': 25.0},
        'v2x': {'period_s': 0.1, 'latency_s': 0.0, 'loss': 0.0, 'noise_s': 0.0,
                'latency_jitter_s': 0.0, 'stale_after_s': 0.0},
        'spat_params': {},
    },
    'vehicle': {
        'entry_speed': 5.0,
        'start_s': -10.0,
        'disturbance': {'actuator_delay_s': 0.0, 'actuator_lag_s': 0.0, 'gain_error': 0.0,
                        'speed_noise': 0.0, 'speed_bias': 0.0, 'accel_noise': 0.0,
                        'accel_bias': 0.0, 'report_jitter_s': 0.0, 'grade_pct': 0.0},
        'ecu_params': {},
        'bridge_params': {},
    },
    'planner': {'plugin': 'optimization', 'params': {}, 'plugin_params': {}},
    'tracker': {'params': {}},
    'run': {'kind': 'resilience', 'seed': 1,
            'limits': {'time_s': 120.0, 'ready_s': 60.0, 'stop_s': 10.0, 'end_on_exit': True},
            'control_rt_priority': 10, 'control_nice': -5},
    'evaluation': {'w1': 1.0, 'w2': 1.0, 'enabled': True},
    # Accepted so a full-graph card loads unchanged; they have no meaning without a graph.
    'can': {'interface': '', 'channel': ''},
    'recorder': {'compression': 'zstd', 'can_log': True, 'params': {}},
    'output': {'dir': '', 'run_dir': ''},
}

_FREE_TABLES = {('scenario', 'spat_params'), ('vehicle', 'ecu_params'),
                ('vehicle', 'bridge_params'), ('planner', 'params'),
                ('planner', 'plugin_params'), ('tracker', 'params'), ('recorder', 'params')}


class CardSectionError(ValueError):
    """The card dict has a key this mapping does not know, or a section is not a mapping."""


def _merge(base: dict, data: dict, path: tuple[str, ...], problems: list[str]) -> dict:
    out = copy.deepcopy(base)
    for key, value in data.items():
        where = '.'.join((*path, str(key)))
        if key not in base:
            problems.append(f'{where}: unknown card key')
            continue
        sub = (*path, key)
        if sub in _FREE_TABLES:
            if not isinstance(value, dict):
                problems.append(f'{where}: must be a mapping')
                continue
            out[key] = {**out[key], **value}
        elif isinstance(base[key], dict):
            if not isinstance(value, dict):
                problems.append(f'{where}: must be a mapping')
                continue
            out[key] = _merge(base[key], value, sub, problems)
        else:
            out[key] = value
    return out


def set_path(data: dict, dotted: str, value) -> None:
    """data['a']['b'] = value for 'a.b' (free tables take the rest of the path as one name)."""
    parts = dotted.split('.')
    node = data
    for i, part in enumerate(parts[:-1]):
        if tuple(parts[:i + 1]) in _FREE_TABLES:
            node = node.setdefault(part, {})
            node['.'.join(parts[i + 1:])] = value
            return
        node = node.setdefault(part, {})
    node[parts[-1]] = value


def resolve_card(data: dict | None = None, overrides: dict[str, Any] | None = None) -> dict:
    """The default card merged with `data`, then dotted `overrides`; unknown keys raise."""
    raw = copy.deepcopy(data or {})
    for key, value in (overrides or {}).items():
        set_path(raw, key, value)
    problems: list[str] = []
    card = _merge(DEFAULT_CARD, raw, (), problems)
    if problems:
        raise CardSectionError('invalid card sections:\n  - ' + '\n  - '.join(problems))
    return card


def load_card_file(path: str) -> dict:
    with open(path, encoding='utf-8') as handle:
        data = yaml.safe_load(handle) or {}
    if not isinstance(data, dict):
        raise CardSectionError(f'{path}: the top level must be a mapping')
    return data
