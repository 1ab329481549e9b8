"""Card loading, validation (every kind of bad card names its key path) and resolution."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from eco_bringup.card import (
    CardError,
    apply_overrides,
    dump_card,
    load_card,
    parse_card,
    resolve,
)
from eco_bringup.schema import describe

CARDS = Path(__file__).resolve().parents[1] / 'config' / 'cards'


def _problems(data) -> list[str]:
    with pytest.raises(CardError) as info:
        parse_card(data)
    return info.value.problems


def test_default_card_is_the_reference_experiment():
    card = load_card(CARDS / 'default.yaml')
    assert card.name == 'default'
    assert card.planner.plugin == 'optimization'
    sig = card.scenario.signal
    assert (sig.red_s, sig.yellow_s, sig.green_s) == (34.8, 3.2, 55.1)
    assert card.scenario.stop_line == 160.0
    assert card.exit_point == 190.0
    assert card.vehicle.entry_speed == 5.0
    assert card.scenario.red_extension.seconds == 0.0


def test_every_shipped_card_validates():
    shipped = sorted(p.name for p in CARDS.glob('*.yaml'))
    assert {'default.yaml', 'soak.yaml'} <= set(shipped), shipped  # the glob found them
    for name in shipped:
        load_card(CARDS / name)


def test_minimal_card_gets_every_default():
    card = parse_card({'name': 'x'})
    assert card.run.limits.time_s == 120.0
    assert card.can.interface == ''
    assert card.scenario.v2x.period_s == 0.1


@pytest.mark.parametrize('data, expected', [
    ({'name': 'x', 'scenario': {'signal': {'red': 30}}},
     'scenario.signal.red: unknown key (known keys: red_s'),
    ({'name': 'x', 'scenario': {'signal': {'red_s': 'long'}}},
     'scenario.signal.red_s: must be a number, got str'),
    ({'name': 'x', 'scenario': {'signal': {'red_s': -1.0}}},
     'scenario.signal.red_s: -1.0 s is below the minimum 0.1 s'),
    ({'name': 'x', 'scenario': {'v2x': {'loss': 1.5}}},
     'scenario.v2x.loss: 1.5 is above the maximum 1.0'),
    ({'name': 'x', 'planner': {'plugin': 'mpc'}},  # then every installed one, a user's too
     "planner.plugin: unknown planner 'mpc'; available planners: analytical, "),
    ({'name': 'x', 'run': {'seed': 1.5}}, 'run.seed: must be an integer, got float'),
    ({'name': 'x', 'run': {'limits': {'end_on_exit': 'yes'}}},
     'run.limits.end_on_exit: must be true or false'),
    ({'name': 'x', 'scenario': {'signal': {'red_s': float('nan')}}},
     'scenario.signal.red_s: must be finite'),
    ({'name': 'x', 'scenario': 'fast'}, 'scenario: must be a mapping, got str'),
    ({'name': 'x', 'tracker': {'params': {'kp_s': {'a': 1}}}},
     'tracker.params.kp_s: ROS parameters are scalars or lists'),
    ({'scenario': {}}, 'name: missing (required)'),
    ({'name': 'bad name/..'}, 'name: '),
    ({'name': 'x', 'run': {'kind': 'robustness'},
      'scenario': {'red_extension': {'seconds': 2.0}}},
     'run.kind: robustness (R) measures internal disturbance only'),
    ({'name': 'x', 'scenario': {'red_extension': {'seconds': 2.0, 'trigger': 'none'}}},
     'scenario.red_extension.seconds: a red extension needs a trigger'),
    ({'name': 'x', 'scenario': {'red_extension': {'seconds': 2.0, 'distance': 200.0}}},
     'scenario.red_extension.distance: 200.0 m puts the trigger before the zone entry'),
    ({'name': 'x', 'can': {'channel': 'vcan1'}}, 'can.channel: a channel needs can.interface'),
    ({'name': 'x', 'scenario': {'signal': {'anchor': 'absolute'}}},
     'scenario.signal.cycle_start: anchor absolute needs'),
    ({'name': 'x', 'planner': {'params': {'planner': 'analytical'}}},
     'planner.params.planner: choose the plugin with planner.plugin'),
])
def test_bad_card_names_key_and_reason(data, expected):
    problems = _problems(data)
    assert any(p.startswith(expected) for p in problems), problems


def test_all_problems_are_reported_at_once():
    problems = _problems({'name': 'x', 'scenario': {'signal': {'red_s': -1, 'green': 3}},
                          'run': {'seed': 'a'}})
    assert len(problems) == 3, problems


def test_file_errors_are_clear(tmp_path):
    missing = tmp_path / 'nope.yaml'
    with pytest.raises(CardError, match='cannot read the card'):
        load_card(missing)
    broken = tmp_path / 'broken.yaml'
    broken.write_text('name: [unclosed\n')
    with pytest.raises(CardError, match='not valid YAML'):
        load_card(broken)
    empty = tmp_path / 'empty.yaml'
    empty.write_text('')
    with pytest.raises(CardError, match='the file is empty'):
        load_card(empty)
    listy = tmp_path / 'list.yaml'
    listy.write_text('- 1\n')
    with pytest.raises(CardError, match='top level must be a mapping'):
        load_card(listy)


def test_name_defaults_to_the_file_stem(tmp_path):
    path = tmp_path / 'my_card.yaml'
    path.write_text('planner: {plugin: analytical}\n')
    assert load_card(path).name == 'my_card'


def test_overrides_dotted_and_nested():
    base = {'name': 'x', 'planner': {'plugin': 'optimization', 'params': {'a': 1}}}
    out = apply_overrides(base, ['planner.plugin=analytical', 'run.seed=7',
                                 'scenario.red_extension.seconds=4'])
    card = parse_card(out)
    assert card.planner.plugin == 'analytical'
    assert card.planner.params == {'a': 1}
    assert card.run.seed == 7
    assert card.scenario.red_extension.seconds == 4.0
    assert base['planner']['plugin'] == 'optimization'  # the input is not modified
    with pytest.raises(CardError, match='key.path=value'):
        apply_overrides(base, ['planner.plugin'])


def test_resolve_fixes_transport_and_run_dir(tmp_path):
    card = parse_card({'name': 'demo'})
    env = {'ECO_RUNS_DIR': str(tmp_path), 'ECO_CAN_INTERFACE': 'udp_multicast'}
    resolved = resolve(card, env=env)
    assert resolved.can.interface == 'udp_multicast'
    assert resolved.can.channel == '239.74.163.2'
    run_dir = Path(resolved.output.run_dir)
    assert run_dir.parent == tmp_path
    assert run_dir.name.endswith('-demo') and run_dir.name[:8].isdigit()
    explicit = resolve(parse_card({'name': 'd', 'can': {'interface': 'virtual'}}), env={})
    assert explicit.can == type(explicit.can)('virtual', 'eco_virtual')


def test_resolved_card_round_trips(tmp_path):
    card = resolve(load_card(CARDS / 'default.yaml'), env={'ECO_RUNS_DIR': str(tmp_path)})
    path = tmp_path / 'card.yaml'
    dump_card(card, path)
    again = load_card(path)
    assert again == card
    assert yaml.safe_load(path.read_text())['can']['interface'] in ('socketcan',
                                                                   'udp_multicast')


def test_schema_describes_every_leaf_with_a_doc():
    rows = describe(type(parse_card({'name': 'x'})))
    paths = {r.path for r in rows}
    assert {'scenario.signal.red_s', 'vehicle.disturbance.actuator_delay_s',
            'scenario.v2x.loss', 'run.limits.time_s', 'can.interface'} <= paths
    assert all(r.doc for r in rows)
