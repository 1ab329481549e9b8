import logging
from pathlib import Path

import pytest
from eco_common.params import ParameterError, ParamSpec
from eco_planner_pkg.cycle import make_planner_cycle
from eco_planner_pkg.plugin_api import PlannerPlugin
from eco_planner_pkg.registry import (
    UnknownPlannerError,
    available_planners,
    load_planner,
    loadable_planners,
    planner_class,
    shipped_planners,
)
from eco_planner_pkg.testing import write_plugin_distribution

BUNDLED = {'stop_and_go', 'analytical', 'optimization', 'external'}


def test_bundled_plugins_are_registered():
    assert BUNDLED <= set(available_planners())
    classes = loadable_planners()
    assert BUNDLED <= set(classes)
    for name in BUNDLED:
        assert issubclass(classes[name], PlannerPlugin) and classes[name].name == name


def test_unknown_planner_lists_the_available_ones():
    with pytest.raises(UnknownPlannerError) as info:
        load_planner('no_such_planner', {})
    msg = str(info.value)
    assert 'no_such_planner' in msg
    for name in BUNDLED:
        assert name in msg


def test_load_configures_with_params():
    p = load_planner('analytical', {'horizon': 12.0, 'v_exp': 8.0})
    assert p.params['horizon'] == 12.0 and p.limits.v_exp == 8.0 and p.limits.v_max == 9.0


def install_plugins(tmp_path, monkeypatch, module: str, source: str, entries: dict) -> Path:
    """A real distribution on sys.path (eco_planner_pkg.testing)."""
    write_plugin_distribution(tmp_path, module, source, entries)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


@pytest.fixture
def extra_plugins(tmp_path, monkeypatch):
    """A broken, a wrong-version and a good plugin."""
    return install_plugins(tmp_path, monkeypatch, 'eco_extra_plugins',
                           'from eco_planner_pkg.plugins.analytical import AnalyticalPlanner\n'
                           'class Future(AnalyticalPlanner):\n'
                           '    api_version = 99\n    name = "future"\n'
                           'class Copy(AnalyticalPlanner):\n    name = "copy"\n',
                           {'broken': 'eco_no_such_module_xyz:Planner',
                            'future': 'eco_extra_plugins:Future',
                            'copy': 'eco_extra_plugins:Copy'})


def test_broken_plugins_are_logged_and_skipped(extra_plugins, caplog):
    assert {'broken', 'future', 'copy'} <= set(available_planners())
    with caplog.at_level(logging.WARNING):
        classes = loadable_planners()
    assert 'copy' in classes and BUNDLED <= set(classes)
    assert 'broken' not in classes and 'future' not in classes
    assert 'broken' in caplog.text and 'failed to import' in caplog.text
    assert 'API version 99' in caplog.text
    with pytest.raises(UnknownPlannerError) as info:
        load_planner('broken', {})
    assert 'copy' in str(info.value) and 'broken' not in info.value.available
    assert load_planner('copy', {}).name == 'copy'


@pytest.fixture
def third_party_plugins(tmp_path, monkeypatch):
    """Third-party plugins: one declaring its parameters as read-only ParamSpec rows (API
    v2), one still on API v1, one with a writable parameter, one with a v1-style row."""
    return install_plugins(tmp_path, monkeypatch, 'eco_param_plugins', (
        'from collections import namedtuple\n'
        'from eco_common.params import ParamSpec\n'
        'from eco_planner_pkg.plugins.analytical import AnalyticalPlanner\n'
        'class Tuned(AnalyticalPlanner):\n'
        '    name = "tuned"\n'
        '    parameters = AnalyticalPlanner.parameters + (\n'
        '        ParamSpec("gain", 1.0, "a gain", 0.0, 2.0, read_only=True),\n'
        '        ParamSpec("mode", "soft", "driving mode", read_only=True,\n'
        '                  choices=("soft", "firm")),\n'
        '    )\n'
        'from eco_planner_pkg.plugin_api import PluginParam\n'
        'class Legacy(AnalyticalPlanner):\n    api_version = 1\n    name = "legacy"\n'
        '    parameters = (PluginParam("gain", 1.0, "a gain", 0.0, 2.0),\n'
        '                  PluginParam("mode", "soft", "mode", choices=("soft", "firm")))\n'
        'class Future(AnalyticalPlanner):\n    api_version = 4\n    name = "future3"\n'
        'class Writable(AnalyticalPlanner):\n'
        '    name = "writable"\n'
        '    parameters = (ParamSpec("gain", 1.0, "a gain", 0.0, 2.0),)\n'
        'Row = namedtuple("Row", "name default description")\n'
        'class OldRow(AnalyticalPlanner):\n'
        '    name = "old_row"\n'
        '    parameters = (Row("gain", 1.0, "a gain"),)\n'),
        {'tuned': 'eco_param_plugins:Tuned', 'legacy': 'eco_param_plugins:Legacy',
         'future3': 'eco_param_plugins:Future',
         'writable': 'eco_param_plugins:Writable', 'old_row': 'eco_param_plugins:OldRow'})


def test_a_plugins_param_specs_are_checked_by_the_cycle(third_party_plugins):
    cycle = make_planner_cycle({'planner': 'tuned', 'tuned.gain': 1.5, 'tuned.mode': 'firm'})
    assert cycle.plugin.params['gain'] == 1.5 and cycle.plugin.params['mode'] == 'firm'
    with pytest.raises(ParameterError) as info:
        make_planner_cycle({'planner': 'tuned', 'tuned.mode': 'hard', 'tuned.gain': 3.0})
    assert "tuned.mode: 'hard' is not one of soft, firm" in str(info.value)
    assert 'tuned.gain: 3.0 is above the maximum 2.0' in str(info.value)
    # a third-party plugin is not one the package ships (config/planner.yaml leaves it out)
    assert 'tuned' in available_planners() and 'tuned' not in shipped_planners()
    assert BUNDLED == set(shipped_planners())


def test_plugins_whose_parameters_the_node_cannot_declare_are_skipped(third_party_plugins,
                                                                       caplog):
    with caplog.at_level(logging.WARNING):
        loaded = loadable_planners()
    assert {'tuned', 'legacy'} <= set(loaded)
    assert not {'future3', 'writable', 'old_row'} & set(loaded)
    log = caplog.text
    assert "planner plugin 'future3' has API version 4, expected 3 or 1 or 2; skipped" in log
    assert ("'writable' (eco_param_plugins:Writable): parameter 'gain' is not read_only "
            "(configure() reads it once, so a runtime change would be ignored); skipped") in log
    assert "'old_row' (eco_param_plugins:OldRow): parameter Row(name='gain'" in log
    assert 'is not an eco_common.params.ParamSpec; skipped' in log


def test_a_version_1_plugin_still_loads_and_its_parameters_are_checked(third_party_plugins):
    # API v2 was a compatible bump: v1's PluginParam rows become read-only ParamSpec rows
    params = planner_class('legacy').parameters
    assert all(isinstance(p, ParamSpec) and p.read_only for p in params)
    make_planner_cycle({'planner': 'legacy', 'legacy.gain': 1.5, 'legacy.mode': 'firm'})
    with pytest.raises(ParameterError) as info:
        make_planner_cycle({'planner': 'legacy', 'legacy.mode': 'hard'})
    assert "legacy.mode: 'hard' is not one of soft, firm" in str(info.value)


def test_the_shipped_plugins_parameters_are_read_only_param_specs():
    for name in BUNDLED:
        params = planner_class(name).parameters
        assert params and all(isinstance(p, ParamSpec) and p.read_only for p in params), name
