"""node_set: one generator of command lines for eco-run and the launch file."""
from __future__ import annotations

import importlib.util
import py_compile
from pathlib import Path

import pytest
import yaml
from eco_bringup.card import CardError, load_card, parse_card, resolve
from eco_bringup.launch_support import prepare
from eco_bringup.nodeset import node_set

PKG = Path(__file__).resolve().parents[1]
DEFAULT = PKG / 'config' / 'cards' / 'default.yaml'
ENV = {'ECO_CAN_INTERFACE': 'udp_multicast'}


def _specs(tmp_path, overrides=None):
    card = resolve(load_card(DEFAULT, overrides), env={**ENV, 'ECO_RUNS_DIR': str(tmp_path)})
    return card, node_set(card, tmp_path / 'run')


def _ros_params(spec) -> dict:
    return yaml.safe_load(Path(spec.params_file).read_text())['/**']['ros__parameters']


def test_order_names_and_recorder_last(tmp_path):
    _, specs = _specs(tmp_path)
    names = [s.name for s in specs]
    assert names == ['recorder', 'ecu', 'bridge', 'spat', 'planner', 'tracker', 'monitor']
    # The vehicle (ECU sim) starts only once every ROS node is up and discovered.
    assert [s.name for s in specs if s.start_stage == 1] == ['ecu']
    by_stop = [s.name for s in sorted(specs, key=lambda s: s.stop_order)]
    assert by_stop[-1] == 'recorder' and by_stop[0] == 'tracker'
    for spec in specs:
        assert spec.env['ECO_CAN_INTERFACE'] == 'udp_multicast'
        assert spec.env['ECO_CAN_CHANNEL'] == '239.74.163.2'
        assert spec.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
        if spec.name not in ('ecu', 'monitor'):
            assert spec.argv[1:3] == ('--ros-args', '--params-file')
            assert spec.argv[-2:] == ('-r', f'__node:={spec.ready_check.value[1:]}')


def test_the_v2x_bridge_stops_after_its_sender_and_the_planner(tmp_path):
    _, specs = _specs(tmp_path, ['scenario.v2x.transport=etsi_spatem'])
    by_stop = [s.name for s in sorted(specs, key=lambda s: s.stop_order)]
    assert by_stop.index('planner') < by_stop.index('spat') < by_stop.index('v2x') \
        < by_stop.index('recorder'), by_stop


def test_scenario_reaches_spat_sim_parameters(tmp_path):
    _, specs = _specs(tmp_path, ['scenario.red_extension.seconds=4',
                                 'scenario.v2x.loss=0.1', 'run.seed=9'])
    spat = _ros_params(next(s for s in specs if s.name == 'spat'))
    assert spat['red_extension_s'] == 4.0
    assert spat['trigger_mode'] == 'distance' and spat['trigger_distance_m'] == 50.0
    assert spat['anchor'] == 'vehicle_entry'
    assert (spat['red_s'], spat['green_s'], spat['yellow_s']) == (34.8, 55.1, 3.2)
    assert spat['loss_probability'] == 0.1 and spat['seed'] == 9
    assert spat['horizon_cycles'] == 2  # package defaults are kept


def test_disturbances_reach_the_ecu_config(tmp_path):
    _, specs = _specs(tmp_path, ['vehicle.disturbance.actuator_delay_s=0.2',
                                 'vehicle.disturbance.actuator_lag_s=0.3',
                                 'vehicle.disturbance.gain_error=-0.05',
                                 'vehicle.disturbance.grade_pct=1.0', 'run.seed=5'])
    ecu = next(s for s in specs if s.name == 'ecu')
    cfg = yaml.safe_load(Path(ecu.params_file).read_text())
    dist = cfg['disturbances']
    assert dist['extra_delay_s'] == 0.2 and dist['gain_error'] == -0.05
    assert dist['seed'] == 5
    assert ecu.argv[ecu.argv.index('--seed') + 1] == '5'
    if 'ecu' in cfg:  # with the package's defaults present
        assert cfg['ecu']['s0'] == -10.0 and cfg['ecu']['v0'] == 5.0
        assert dist['throttle_tau_s'] == pytest.approx(0.25 + 0.3)
        vehicle = yaml.safe_load(Path(cfg['vehicle']).read_text())
        assert vehicle['grade_pct'] == 1.0 and vehicle['mass_kg'] > 0


def test_planner_plugin_and_its_parameters(tmp_path):
    _, specs = _specs(tmp_path, ['planner.plugin=analytical',
                                 'planner.plugin_params.horizon=45.0',
                                 'planner.params.continuity.enabled=false',
                                 'planner.params.spat_timeout=0.7'])
    planner = _ros_params(next(s for s in specs if s.name == 'planner'))
    assert planner['planner'] == 'analytical'
    assert planner['analytical']['horizon'] == 45.0      # plugin_params -> <plugin>.<name>
    assert planner['continuity']['enabled'] is False     # a dotted node parameter
    assert planner['spat_timeout'] == 0.7
    assert planner['optimization']['horizon_steps'] == 360  # other defaults are kept


def test_a_plugin_parameter_typo_is_one_error_with_a_suggestion(tmp_path):
    with pytest.raises(CardError) as err:
        _specs(tmp_path, ['planner.plugin_params.deadlin_ms=5'])
    assert len(err.value.problems) == 1, err.value.problems
    problem = err.value.problems[0]
    assert problem.startswith("planner.plugin_params.deadlin_ms: not a parameter of planner "
                              "'optimization' (did you mean deadline_ms?)")
    assert not (tmp_path / 'run').exists()  # found before anything is created


def test_unknown_node_parameter_is_refused_with_its_path(tmp_path):
    card = resolve(parse_card({'name': 'x', 'scenario': {'spat_params': {'red_seconds': 3}},
                               'tracker': {'params': {'kp': 1.0}}}), env=ENV)
    with pytest.raises(CardError) as info:
        node_set(card, tmp_path)
    text = str(info.value)
    assert 'scenario.spat_params.red_seconds: not a parameter of spat_sim_node' in text
    assert 'tracker.params.kp: not a parameter of eco_tracker_node' in text


def test_free_table_values_take_their_parameters_type_or_are_refused(tmp_path):
    # a YAML 500 for a double parameter would stop the node at start ("expecting type
    # DOUBLE"): the card takes it as 500.0
    _, specs = _specs(tmp_path, ['planner.plugin_params.deadline_ms=500'])
    planner = _ros_params(next(s for s in specs if s.name == 'planner'))
    assert planner['optimization']['deadline_ms'] == 500.0
    assert isinstance(planner['optimization']['deadline_ms'], float)
    card = resolve(parse_card({'name': 'x', 'tracker': {'params': {'kp_s': 'fast'}},
                               'planner': {'params': {'continuity.enabled': 1}},
                               'scenario': {'spat_params': {'horizon_cycles': 2.5}}}), env=ENV)
    with pytest.raises(CardError) as info:
        node_set(card, tmp_path / 'bad')
    problems = info.value.problems
    assert len(problems) == 3, problems
    text = '\n'.join(problems)
    assert "tracker.params.kp_s = 'fast': must be a number" in text
    assert 'planner.params.continuity.enabled = 1: must be a boolean' in text
    assert 'scenario.spat_params.horizon_cycles = 2.5: must be an integer' in text
    assert not (tmp_path / 'bad').exists()  # found before anything is created


def test_free_parameters_override_package_defaults(tmp_path):
    _, specs = _specs(tmp_path, ['tracker.params.kp_s=0.6'])
    assert _ros_params(next(s for s in specs if s.name == 'tracker'))['kp_s'] == 0.6


def test_launch_support_builds_the_same_command_lines_as_eco_run(tmp_path, monkeypatch):
    monkeypatch.setenv('ECO_CAN_INTERFACE', 'udp_multicast')
    run_dir = tmp_path / 'launch_run'
    got_dir, launched = prepare(str(DEFAULT), ['planner.plugin=analytical'], str(run_dir))
    assert got_dir == run_dir.resolve()
    assert (run_dir / 'card.yaml').is_file()
    # eco-run resolves the card the same way; node_set on it gives identical argv.
    card = resolve(load_card(DEFAULT, ['planner.plugin=analytical',
                                       f'output.run_dir={run_dir}']))
    direct = node_set(card, Path(card.output.run_dir))
    assert [s.argv for s in launched] == [s.argv for s in direct]
    assert [s.env for s in launched] == [s.env for s in direct]


def test_launch_file_compiles_and_builds_where_launch_exists(tmp_path):
    path = PKG / 'launch' / 'eco_test.launch.py'
    py_compile.compile(str(path), doraise=True)
    spec = importlib.util.spec_from_file_location('eco_test_launch', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # imports without launch installed
    try:
        from launch import LaunchDescription  # noqa: F401
    except ImportError:  # the pip-only set-up has no launch (a namespace dir may shadow it)
        with pytest.raises(ImportError, match='launch'):
            module.generate_launch_description()
        return
    description = module.generate_launch_description()
    assert type(description).__name__ == 'LaunchDescription'


def test_control_path_priorities_by_role(tmp_path):
    """Tracker above the ECU sim above the bridge, each a step over the card's base; off
    the path, nothing; base 0 switches real-time priority off (niceness stays)."""
    _, specs = _specs(tmp_path)
    env = {s.name: s.launch_env() for s in specs}
    assert {name: e.get('ECO_RT_PRIORITY') for name, e in env.items()} == {
        'recorder': None, 'ecu': '11', 'bridge': '10', 'spat': None, 'planner': None,
        'tracker': '12', 'monitor': None}
    assert {name for name, e in env.items() if 'ECO_NICE' in e} == {'ecu', 'bridge', 'tracker'}
    _, off = _specs(tmp_path / 'off', ['run.control_rt_priority=0'])
    assert not any('ECO_RT_PRIORITY' in s.launch_env() for s in off)
    assert {s.name for s in off if s.launch_env().get('ECO_NICE') == '-5'} == {
        'ecu', 'bridge', 'tracker'}
