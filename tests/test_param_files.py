"""Every installed ROS parameter file (src/*/config/*.yaml with ros__parameters) is exactly
what its node's ParamSpecs generate (eco_bringup.param_files).

Decided: the ParamSpec in the code is the one place a default is written; the YAML file is
generated from it (`eco-params --write`), so a node started with the file and one started
without it get the same value, and a default edited by hand in the YAML fails here (the
check mode, `eco-params --check`) with the file, the key and the command that regenerates
it. The values must read back from YAML
as the spec defaults, type included (ROS refuses a float parameter given an integer, and
PyYAML reads `1e4` as a string).
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from eco_bringup.node_params import flatten
from eco_bringup.param_files import (
    REGENERATE,
    difference,
    param_files,
    stale_message,
    yaml_value,
)
from eco_common.params import ParamSpec

from eco_bringup import param_files as generator
from eco_control_pkg import parameters as tracker_parameters

ROOT = Path(__file__).resolve().parents[1]
PARAM_FILES = sorted(p for p in ROOT.glob('src/*/config/*.yaml')
                     if 'ros__parameters' in p.read_text())
GENERATED = param_files()


def _id(pf) -> str:
    return f'{pf.path.parents[1].name}/{pf.path.name}'


def test_every_parameter_file_is_generated():
    generated = {pf.path.resolve() for pf in GENERATED}
    assert {p.resolve() for p in PARAM_FILES} == generated
    assert {'spat_sim.yaml', 'dbw_bridge.yaml', 'tracker.yaml', 'planner.yaml',
            'recorder.yaml'} <= {p.name for p in generated}


def test_the_check_mode_passes_on_the_committed_files(capsys):
    code = generator.main(['--check'])
    assert code == 0, capsys.readouterr().err


@pytest.mark.parametrize('pf', GENERATED, ids=_id)
def test_the_committed_file_is_what_the_specs_generate(pf):
    why = difference(pf)
    assert not why, stale_message(pf, why)


@pytest.fixture
def copied_src(tmp_path, monkeypatch):
    """A copy of the generated files in a tmp src/, which the generator then works on."""
    src = tmp_path / 'src'
    (src / 'eco_bringup').mkdir(parents=True)
    (src / 'eco_bringup' / 'package.xml').write_text('<package/>')
    for pf in GENERATED:
        target = src / pf.path.relative_to(generator.SRC)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(pf.path.read_text())
    monkeypatch.setattr(generator, 'SRC', src)
    return src


def test_the_check_mode_fails_naming_the_stale_file_and_key_and_write_repairs_it(
        copied_src, capsys):
    tracker = copied_src / 'eco_control_pkg' / 'config' / 'tracker.yaml'
    text = tracker.read_text()
    assert '    kp_v: 1.5\n' in text
    tracker.write_text(text.replace('    kp_v: 1.5\n', '    kp_v: 2.5\n', 1))
    assert generator.main(['--check']) == 1
    err = capsys.readouterr().err
    assert err.splitlines() == [
        'src/eco_control_pkg/config/tracker.yaml: not what its ParamSpecs generate (kp_v is '
        f'2.5 in the file, 1.5 in its ParamSpec); edit the spec, not the file, then run '
        f'`{REGENERATE}`']
    assert generator.main([]) == 1           # checking is the default
    capsys.readouterr()
    assert generator.main(['--write']) == 0
    assert 'wrote src/eco_control_pkg/config/tracker.yaml (kp_v' in capsys.readouterr().out
    assert tracker.read_text() == text
    assert generator.main(['--check']) == 0


def test_a_new_param_spec_is_all_a_new_parameter_takes(copied_src, monkeypatch, capsys):
    """Adding a parameter: a ParamSpec row in the node's table, then `eco-params --write`."""
    new = ParamSpec('feedforward_lead_s', 0.1, 'a new parameter', 0.0, 1.0)
    monkeypatch.setattr(tracker_parameters, 'SPECS', (*tracker_parameters.SPECS, new))
    assert generator.main(['--check']) == 1
    assert 'feedforward_lead_s is missing' in capsys.readouterr().err
    assert generator.main(['--write']) == 0
    tracker = copied_src / 'eco_control_pkg' / 'config' / 'tracker.yaml'
    assert '    # a new parameter; [0.0, 1.0]\n    feedforward_lead_s: 0.1\n' in tracker.read_text()
    assert generator.main(['--check']) == 0


@pytest.mark.parametrize('pf', GENERATED, ids=_id)
def test_the_generated_file_reads_back_as_the_spec_defaults(pf):
    specs = pf.specs()
    doc = yaml.safe_load(pf.render())
    assert list(doc) == [pf.node]
    values = flatten(doc[pf.node]['ros__parameters'])
    assert list(values) == list(specs)
    problems = []
    for name, spec in specs.items():
        value = values[name]
        if type(value) is not type(spec.default) or value != spec.default:
            problems.append(f'{name}: YAML reads {value!r}, the spec default is '
                            f'{spec.default!r}')
        if not spec.description:
            problems.append(f'{name}: no description')
        reason = spec.problem(spec.default)
        if reason:
            problems.append(f'{name}: the spec default {spec.default!r} {reason}')
    assert not problems, '\n'.join(problems)


def test_the_planner_file_holds_each_shipped_plugins_parameters_under_its_prefix():
    from eco_planner_pkg.registry import planner_class, shipped_planners
    planner, = (pf for pf in GENERATED if pf.node == 'eco_planner_node')
    names = set(planner.specs())
    assert {'optimization', 'analytical', 'stop_and_go'} <= set(shipped_planners())
    for plugin in shipped_planners():
        params = planner_class(plugin).parameters
        assert params and {f'{plugin}.{p.name}' for p in params} <= names


@pytest.mark.parametrize('value', [1e4, 1.0e-6, 6e-05, 1e16, -1e12, 0.1, -0.0, 3e-4, 65536,
                                   True, '', 'none', 'null', 'yes', 'a: b', "it's", [''],
                                   [0.0], ['a', 'b']])
def test_values_survive_yaml_with_their_type(value):
    text = yaml_value(value)
    back = yaml.safe_load(text)
    assert type(back) is type(value) and back == value, text
    if isinstance(value, float):
        assert math.copysign(1.0, back) == math.copysign(1.0, value)


def test_a_default_edited_by_hand_fails_with_the_command_to_regenerate():
    planner, = (pf for pf in GENERATED if pf.node == 'eco_planner_node')
    text = planner.render().replace('    stop_line: 160.0\n', '    stop_line: 150.0\n', 1)
    why = difference(planner, text)
    assert why == 'stop_line is 150.0 in the file, 160.0 in its ParamSpec'
    assert stale_message(planner, why) == (
        'src/eco_planner_pkg/config/planner.yaml: not what its ParamSpecs generate (stop_line '
        'is 150.0 in the file, 160.0 in its ParamSpec); edit the spec, not the file, then '
        f'run `{REGENERATE}`')
    comment_only = planner.render().replace('# expected (cruise) speed', '# cruise speed', 1)
    line = planner.render().splitlines().index('    # expected (cruise) speed (m/s); [0.5, '
                                               '60.0]; read-only') + 1
    assert difference(planner, comment_only) == (
        "the values are the specs' defaults; the comments or the layout differ from line "
        f'{line}')
