import logging

import pytest
from eco_planner_pkg.plugin_api import PlannerPlugin
from eco_planner_pkg.registry import (
    UnknownPlannerError,
    available_planners,
    load_planner,
    loadable_planners,
)

BUNDLED = {'stop_and_go', 'analytical', 'optimization'}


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


@pytest.fixture
def extra_plugins(tmp_path, monkeypatch):
    """A real distribution on sys.path with a broken, a wrong-version and a good plugin."""
    (tmp_path / 'eco_extra_plugins.py').write_text(
        'from eco_planner_pkg.plugins.analytical import AnalyticalPlanner\n'
        'class Future(AnalyticalPlanner):\n    api_version = 99\n    name = "future"\n'
        'class Copy(AnalyticalPlanner):\n    name = "copy"\n')
    dist = tmp_path / 'eco_extra_plugins-0.0.dist-info'
    dist.mkdir()
    (dist / 'METADATA').write_text('Metadata-Version: 2.1\nName: eco-extra-plugins\n'
                                   'Version: 0.0\n')
    (dist / 'entry_points.txt').write_text(
        '[eco_planner.planners]\n'
        'broken = eco_no_such_module_xyz:Planner\n'
        'future = eco_extra_plugins:Future\n'
        'copy = eco_extra_plugins:Copy\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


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
