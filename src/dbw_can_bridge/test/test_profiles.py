"""The DBW profile registry: entry points, the unknown-name error, a third profile."""
from __future__ import annotations

import importlib
import sys

import pytest
from dbw_can_bridge.ecu import EcuCore
from dbw_can_bridge.profile_api import DBW_PROFILE_API_VERSION, DbwProfile
from dbw_can_bridge.profiles import (
    GROUP,
    UnknownProfileError,
    available_profiles,
    load_profile,
    loadable_profiles,
)
from dbw_can_bridge.protocol import EcuState
from dbw_can_bridge.sim_harness import PARAMS


def test_the_bench_and_pacmod3_profiles_load_with_the_current_api():
    for name in ('eco_dbw', 'pacmod3'):
        profile = load_profile(name)
        assert isinstance(profile, DbwProfile) and profile.name == name
        assert profile.api_version == DBW_PROFILE_API_VERSION
        assert profile.dbc_path().is_file()
    assert load_profile('').name == 'eco_dbw'  # the default


def test_an_unknown_profile_names_the_available_ones():
    with pytest.raises(UnknownProfileError, match=r"unknown DBW profile 'pacmod9' \(did you mean "
                                                  r'pacmod3\?\); available DBW profiles: '
                                                  r'.*eco_dbw.*pacmod3'):
        load_profile('pacmod9')


@pytest.fixture
def test_distribution(tmp_path, monkeypatch):
    """A test-only distribution whose entry points register profiles in the group."""
    dist = tmp_path / 'tiny_test_profile-0.1.dist-info'
    dist.mkdir()
    (dist / 'METADATA').write_text('Metadata-Version: 2.1\nName: tiny-test-profile\n'
                                   'Version: 0.1\n')
    (dist / 'entry_points.txt').write_text(
        f'[{GROUP}]\ntiny_test = tiny_profile:TinyTestProfile\n'
        'broken = tiny_profile:NotAProfile\nmissing = no_such_module:Profile\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(__import__('pathlib').Path(__file__).parent))
    importlib.invalidate_caches()
    yield
    sys.modules.pop('tiny_profile', None)


def test_a_third_profile_needs_only_its_module_and_entry_point(test_distribution, caplog):
    assert 'tiny_test' in available_profiles()
    profile = load_profile('tiny_test')
    assert profile.command_period_s == 0.025
    ecu = EcuCore(PARAMS, profile=profile)
    assert ecu.state is EcuState.MANUAL and ecu.profile is profile
    # broken registrations are skipped with a reason, never fatal
    assert set(loadable_profiles()) >= {'eco_dbw', 'pacmod3', 'tiny_test'}
    assert 'broken' not in loadable_profiles() and 'missing' not in loadable_profiles()
    assert 'not a DbwProfile' in caplog.text and 'failed to import' in caplog.text
    with pytest.raises(UnknownProfileError, match='tiny_test'):
        load_profile('broken')
