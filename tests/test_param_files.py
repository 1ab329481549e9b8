"""Every installed ROS parameter file (src/*/config/*.yaml with ros__parameters) against its
node's ParamSpec table: the same names, and each YAML value equal to the spec default.

Decided: equal, not merely valid. The YAML file is the shipped default (what eco-run and
the launch file pass with --params-file) and the ParamSpec default is what a node started
without it gets; two different "defaults" for one parameter would make the same node
behave differently depending on how it was started. So a value is stated in both places
and this test keeps them one value: same type too (ROS refuses a float parameter given an
integer), inside the spec's range and choices. A YAML name the node does not declare, or a
declared parameter missing from the YAML, fails.
"""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PARAM_FILES = sorted(p for p in ROOT.glob('src/*/config/*.yaml')
                     if 'ros__parameters' in p.read_text())


def _specs_of(node: str) -> dict:
    """{full parameter name: ParamSpec} as the node declares them."""
    if node == 'spat_sim_node':
        from spat_sim.node import PARAMS
        specs = PARAMS
    elif node == 'dbw_bridge':
        from dbw_can_bridge.bridge_node import PARAMS
        specs = PARAMS
    elif node == 'eco_tracker_node':
        from eco_control_pkg.parameters import SPECS
        specs = SPECS
    elif node == 'eval_recorder':
        from eval_recorder.recorder_node import PARAMS
        specs = PARAMS
    elif node == 'eco_planner_node':
        from eco_planner_pkg.parameters import NODE_PARAMS, plugin_spec
        from eco_planner_pkg.registry import available_planners, planner_class
        out = {s.name: s for s in NODE_PARAMS}
        for name in sorted(available_planners()):  # the node declares the chosen one's
            out.update({f'{name}.{p.name}': plugin_spec(p)
                        for p in planner_class(name).parameters})
        return out
    else:
        raise AssertionError(f'{node}: no ParamSpec table known to this test')
    return {s.name: s for s in specs}


def flatten(values: dict, prefix: str = '') -> dict:
    """ROS parameter names of a YAML mapping: nested keys join with '.'."""
    out = {}
    for key, value in values.items():
        if isinstance(value, dict):
            out.update(flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def test_the_shipped_parameter_files_are_found():
    names = {p.name for p in PARAM_FILES}
    assert {'spat_sim.yaml', 'dbw_bridge.yaml', 'tracker.yaml', 'planner.yaml',
            'recorder.yaml'} <= names, names


@pytest.mark.parametrize('path', PARAM_FILES, ids=lambda p: f'{p.parents[1].name}/{p.name}')
def test_parameter_file_matches_the_node_param_specs(path):
    doc = yaml.safe_load(path.read_text())
    assert isinstance(doc, dict) and len(doc) == 1, f'{path.name}: one node per file'
    (node, body), = doc.items()
    values = flatten(body['ros__parameters'])
    specs = _specs_of(node)
    problems = [f'{name}: in the YAML, not declared by {node}'
                for name in sorted(set(values) - set(specs))]
    problems += [f'{name}: declared by {node}, missing from the YAML'
                 for name in sorted(set(specs) - set(values))]
    for name in sorted(set(values) & set(specs)):
        spec, value = specs[name], values[name]
        reason = spec.problem(spec.default)
        if reason:
            problems.append(f'{name}: the spec default {spec.default!r} {reason}')
        reason = spec.problem(value)
        if reason:
            problems.append(f'{name}: the YAML value {reason}')
        if type(value) is not type(spec.default) or value != spec.default:
            problems.append(f'{name}: YAML {value!r} ({type(value).__name__}) is not the spec '
                            f'default {spec.default!r} ({type(spec.default).__name__})')
    assert not problems, f'{path.relative_to(ROOT)} ({node}):\n  ' + '\n  '.join(problems)
