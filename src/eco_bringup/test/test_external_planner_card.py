"""planner.plugin external: the card names the planner process, eco-run's and the launch
file's node set starts it, the lockstep refuses it; each mistake is one line."""
from __future__ import annotations

import sys

import pytest
from eco_bringup.card import CardError
from eco_bringup.nodeset import EXTERNAL, node_set
from eco_bringup.sim.lockstep import LockstepConfig
from eco_bringup.testing import card_problems, default_card


def test_the_node_set_starts_the_planner_process_the_card_names(tmp_path):
    card = default_card(tmp_path, 'planner.plugin=external',
                 f'planner.external.command={sys.executable} -m my_planner --fast',
                 'planner.external.node=my_planner')
    specs = {s.name: s for s in node_set(card, tmp_path / 'run', write=False)}
    spec = specs[EXTERNAL]
    assert spec.argv == (sys.executable, '-m', 'my_planner', '--fast')
    assert spec.ready_check.value == '/my_planner'
    assert specs['planner'].stop_order < spec.stop_order < specs['spat'].stop_order
    plain = default_card(tmp_path)
    assert EXTERNAL not in {s.name for s in node_set(plain, tmp_path / 'plain', write=False)}


def test_each_mistake_is_one_line(tmp_path):
    assert card_problems(tmp_path, 'planner.plugin=external') == [
        'planner.external.command: planner.plugin external needs the command that starts '
        'the planner process']
    assert card_problems(tmp_path, 'planner.plugin=external',
                     'planner.external.command=no_such_planner_program') == [
        "planner.external.command: 'no_such_planner_program': no such program (not a path "
        'to an executable, nor on PATH)']
    assert card_problems(tmp_path, 'planner.external.command=ls') == [
        "planner.external.command: only used with planner.plugin external (the card runs "
        "'optimization')"]


def test_the_lockstep_cannot_start_a_planner_process():
    with pytest.raises(CardError, match='run it in the full graph'):
        LockstepConfig.from_card({'planner': {'plugin': 'external',
                                              'external': {'command': 'ls'}}})
