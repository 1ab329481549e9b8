"""can.authentication on a card: a fresh per-run key (mode 0600) whose path, never the key,
reaches the ECU sim, the tracker and the bridge through the one card mapping; the lockstep
builds its cores from the same mapping and a run with authentication drives to the end."""
from __future__ import annotations

import math
import os
import stat

import pytest
from dbw_can_bridge.codec import create_auth_key_file, load_auth_key
from eco_bringup.card import parse_card
from eco_bringup.node_params import (
    BRIDGE,
    ECU,
    RUN_KEY_FILE,
    TRACKER,
    create_run_key,
    node_params,
)
from eco_bringup.nodeset import node_set
from eco_bringup.schema import CardError
from eco_bringup.sim import lockstep as L


def _card(**can):
    return parse_card({'name': 'auth', 'can': can})


def test_off_by_default_no_key_and_no_key_file_for_any_node(tmp_path):
    card = _card()
    assert card.can.authentication is False
    params = node_params(card, tmp_path)
    assert [params[n]['auth_key_file'] for n in (ECU, TRACKER, BRIDGE)] == ['', '', '']
    assert create_run_key(card, tmp_path) is None
    assert not (tmp_path / RUN_KEY_FILE).exists()


def test_the_switch_gives_the_three_nodes_the_path_of_one_fresh_private_key(tmp_path):
    card = _card(authentication=True)
    node_set(card, tmp_path)  # what eco-run does before it starts a process
    key_file = tmp_path / RUN_KEY_FILE
    mode = stat.S_IMODE(os.stat(key_file).st_mode)
    assert mode == 0o600, oct(mode)
    key = load_auth_key(key_file)
    assert len(key) == 32
    for node in ('ecu', 'tracker', 'bridge'):
        text = (tmp_path / 'params' / f'{node}.yaml').read_text()
        assert str(key_file) in text and key.hex() not in text  # the path, never the key
    params = node_params(card, tmp_path)
    assert {params[n]['auth_key_file'] for n in (ECU, TRACKER, BRIDGE)} == {str(key_file)}
    # a second run directory gets another key: captures of one run do not authenticate in
    # the next
    other = tmp_path / 'next'
    other.mkdir()
    assert load_auth_key(create_run_key(card, other)) != key


def test_the_key_file_is_created_private_and_never_overwritten(tmp_path):
    old_umask = os.umask(0)  # even with a permissive umask nobody else can read it
    try:
        path = create_auth_key_file(tmp_path / 'k')
    finally:
        os.umask(old_umask)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    before = path.read_text()
    with pytest.raises(FileExistsError):
        create_auth_key_file(path)
    assert path.read_text() == before


def test_a_card_key_file_is_used_as_is_and_a_profile_without_a_mac_is_refused(tmp_path):
    own = create_auth_key_file(tmp_path / 'vehicle.key')
    card = parse_card({'name': 'k', 'vehicle': {'auth_key_file': str(own)}})
    params = node_params(card, tmp_path)
    assert {params[n]['auth_key_file'] for n in (ECU, TRACKER, BRIDGE)} == {str(own)}
    assert create_run_key(card, tmp_path) is None  # no second key beside the card's
    with pytest.raises(CardError, match='pacmod3.*no authenticated commands'):
        parse_card({'name': 'p', 'can': {'authentication': True},
                    'vehicle': {'dbw_profile': 'pacmod3'}})


def test_a_lockstep_run_with_authentication_drives_to_the_end_with_every_core_keyed(
        monkeypatch):
    built = {}

    def spy(name, factory):
        def build(*args, **kwargs):
            built[name] = factory(*args, **kwargs)
            return built[name]
        monkeypatch.setattr(L, name, build)

    for name in ('make_ecu_core', 'make_bridge_core', 'make_tracker_core'):
        spy(name, getattr(L, name))
    r = L.run_lockstep(L.LockstepConfig.from_card({'can': {'authentication': True}}))
    codecs = {'ecu': built['make_ecu_core'].codec, 'bridge': built['make_bridge_core'].codec,
              'tracker': built['make_tracker_core'].frames.codec}
    keys = {name: c.auth_key for name, c in codecs.items()}
    assert None not in keys.values() and len(set(keys.values())) == 1, keys
    ecu = built['make_ecu_core']
    assert ecu.counts.rx_bad_mac == 0 and ecu.counts.rx_conflicts == 0
    assert r.end_reason == 'exit point reached' and L.crossed_on_green(r), r.crossing
    assert r.tracker_errors == []
    g = r.indicator()
    assert g is not None and math.isfinite(g) and abs(g - 1.0) < 0.01, g


def test_resolving_the_card_keeps_the_switch(tmp_path):
    """eco-run resolves the transport before it maps the card; that step once rebuilt the
    can section from interface and channel alone and so turned authentication off."""
    from eco_bringup.card import resolve
    card = resolve(parse_card({'name': 'r', 'can': {'authentication': True},
                               'output': {'run_dir': str(tmp_path / 'run')}}))
    assert card.can.authentication is True and card.can.interface
    assert node_params(card)[ECU]['auth_key_file'] == str(tmp_path / 'run' / RUN_KEY_FILE)
