"""One card mapping: eco-run, the launch file, the red-light judge and the lockstep all see
the same configuration (node_params), and the judge sees the signal the planner saw."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml
from eco_bringup.card import load_card, parse_card, resolve
from eco_bringup.lifecycle import Lifecycle
from eco_bringup.node_params import ECU, PLANNER, SPAT, flatten, node_params
from eco_bringup.nodeset import node_set, ros_nodes
from eco_bringup.sim.lockstep import (
    LOCKSTEP_DEADLINE_MS,
    LockstepConfig,
    crossed_on_green,
    run_lockstep,
)
from eco_common.trajectory import OdomSample
from spat_sim.factory import make_generator

CARDS = sorted((Path(__file__).resolve().parents[1] / 'config' / 'cards').glob('*.yaml'))
ENV = {'ECO_CAN_INTERFACE': 'udp_multicast'}


def test_the_shipped_cards_are_found():
    assert {p.stem for p in CARDS} >= {'default', 'soak'}


def _written_params(card, run_dir: Path) -> dict[str, dict]:
    """What eco-run hands each process, read back from the files node_set wrote."""
    out = {}
    for key, _node, _order in ros_nodes(card):
        data = yaml.safe_load((run_dir / 'params' / f'{key}.yaml').read_text())
        out[key] = flatten(data['/**']['ros__parameters'])
    out[ECU] = flatten(yaml.safe_load((run_dir / 'params' / 'ecu.yaml').read_text()))
    return out


@pytest.mark.parametrize('path', CARDS, ids=lambda p: p.stem)
def test_eco_run_and_the_lockstep_build_identical_flat_parameters(path, tmp_path):
    card = resolve(load_card(path), env={**ENV, 'ECO_RUNS_DIR': str(tmp_path)})
    run_dir = Path(card.output.run_dir)
    node_set(card, run_dir)
    written = _written_params(card, run_dir)
    lockstep = LockstepConfig.from_card(card).params
    assert set(lockstep) == set(written)
    for node in written:
        expected = dict(written[node])
        if node == PLANNER:
            # the one documented difference: no wall-clock deadline in simulated time
            expected['plan_deadline_ms'] = LOCKSTEP_DEADLINE_MS
            if card.planner.plugin == 'optimization':
                expected['optimization.deadline_ms'] = LOCKSTEP_DEADLINE_MS
        assert lockstep[node] == expected, node


def test_the_default_card_file_is_the_card_schema_defaults():
    card = load_card(CARDS[[p.stem for p in CARDS].index('default')])
    defaults = parse_card({'name': 'default'})
    assert dataclasses.replace(card, description='') == defaults


def _signal_timeline(generator, t_from: float, t_to: float) -> list[tuple[str, float]]:
    """(state, start) of every phase between two times."""
    out, t = [], t_from
    while t < t_to:
        phase = generator.timeline.phase_at(t)
        out.append((phase.state, round(phase.start, 6)))
        t = phase.end + 1e-6
    return out


PLAN_FILE = """schema: eco_signal_plan/1
intersection_id: 1
group_id: 1
stop_line: 160.0
red_s: 28.0
yellow_s: 3.0
green_s: 40.0
"""


@pytest.mark.parametrize('spat_params', [{'red_offset': 6.0}, {'plan_file': 'PLAN'},
                                         {'extension_repeat': True}],
                         ids=['red_offset', 'plan_file', 'extension_repeat'])
def test_the_judge_sees_the_signal_spat_sim_runs(spat_params, tmp_path):
    """Lifecycle.from_card must build the signal from node_params(card)['spat'], not from
    the card's signal block alone (it ignored scenario.spat_params on main)."""
    plan = tmp_path / 'plan.yaml'
    plan.write_text(PLAN_FILE)
    extra = {k: (str(plan) if v == 'PLAN' else v) for k, v in spat_params.items()}
    card = parse_card({'name': 'parity', 'scenario': {
        'spat_params': extra, 'red_extension': {'seconds': 2.0, 'trigger': 'time',
                                                'time': 5.0}}})
    start = 100.0
    judge = Lifecycle.from_card(card, start)
    node = make_generator(node_params(card)[SPAT], start)  # what spat_sim_node runs
    # the same odometry into both: 10 m/s from s = -10 m
    for k in range(0, 8000):
        t = start + k * 0.01
        s = -10.0 + 10.0 * k * 0.01
        judge.on_state(t, s, 10.0)
        node.on_odom(OdomSample(t, s, 10.0))
        node.document(t)
    assert judge.t0 is not None
    assert _signal_timeline(judge.truth.generator, judge.t0, judge.t0 + 200) == \
        _signal_timeline(node, judge.t0, judge.t0 + 200)
    # and the verdict follows it: crossing at t0 + 16 s is judged on that signal
    crossing = judge.t0 + 16.0
    assert judge.crossing_state == node.timeline.phase_at(crossing).state


def test_a_red_offset_card_is_judged_on_the_signal_the_planner_received():
    card = {'scenario': {'spat_params': {'red_offset': 4.0}}, 'planner':
            {'plugin': 'analytical'}}
    result = run_lockstep(LockstepConfig.from_card(card), evaluate=False)
    last = result.spat[-1][1]
    green = next(e for e in last.groups[0].events if e.state == 'green' and
                 e.start > result.t0)
    # red begins 4 s after t0 and lasts 34.8 s: green at t0 + 38.8 s, as received
    assert green.start - result.t0 == pytest.approx(38.8, abs=1e-3)
    assert crossed_on_green(result), result.crossing
    assert result.crossing.t >= green.start


def test_planner_settings_cover_every_declared_node_parameter():
    from eco_planner_pkg.cycle import CycleSettings
    from eco_planner_pkg.parameters import LIMIT_KEYS, NODE_PARAMS
    defaults = {s.name: s.default for s in NODE_PARAMS}
    settings = CycleSettings.from_values(defaults)
    assert settings == CycleSettings()  # the dataclass defaults are the declared ones
    consumed = {f.name for f in dataclasses.fields(CycleSettings)} - {'continuity'}
    consumed |= {f'continuity.{f.name}' for f in dataclasses.fields(settings.continuity)}
    consumed = (consumed - {'min_horizon_s'}) | {'contract.min_horizon_s'}
    assert {s.name for s in NODE_PARAMS} == consumed | set(LIMIT_KEYS) | {'planner'}
