"""Plan files with clear errors; the offline helper agrees with the live generator."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from eco_common.trajectory import OdomSample
from spat_sim.actuation import ExtensionConfig
from spat_sim.generator import GeneratorConfig, SpatGenerator
from spat_sim.offline import OfflineSpat
from spat_sim.plan_file import PlanFileError, load_plan, plan_from_mapping
from spat_sim.signal_plan import SignalPlan

PKG = Path(__file__).resolve().parents[1]
GOOD = {'schema': 'eco_signal_plan/1', 'intersection_id': 7, 'group_id': 2,
        'stop_line': 120.0, 'red_s': 40, 'yellow_s': 4.0, 'green_s': 30.0}


def test_reference_plan_file_is_the_reference_plan():
    assert load_plan(PKG / 'config' / 'peachtree_plan.yaml') == SignalPlan()


def test_plan_file_for_another_intersection(tmp_path):
    path = tmp_path / 'plan.yaml'
    path.write_text(yaml.safe_dump(GOOD))
    plan = load_plan(path)
    assert (plan.intersection_id, plan.group_id, plan.stop_line) == (7, 2, 120.0)
    assert plan.cycle_s == 74.0 and plan.red_offset_s == 0.0


@pytest.mark.parametrize('change, field', [
    ({'schema': 'eco_signal_plan/2'}, 'schema'),
    ({'red_s': None}, 'red_s'),
    ({'green_s': -3.0}, 'green_s'),
    ({'yellow_s': 'long'}, 'yellow_s'),
    ({'grean_s': 30.0}, 'grean_s'),
    ({'intersection_id': 1.5}, 'intersection_id'),
])
def test_bad_plan_files_name_the_field(change, field):
    obj = {**GOOD, **change}
    with pytest.raises(PlanFileError) as info:
        plan_from_mapping(obj, 'x.yaml')
    assert info.value.field == field and str(info.value).startswith('x.yaml: ')


def test_missing_key_unreadable_and_malformed_files(tmp_path):
    obj = dict(GOOD)
    del obj['green_s']
    with pytest.raises(PlanFileError, match='green_s: missing'):
        plan_from_mapping(obj)
    with pytest.raises(PlanFileError, match='cannot read'):
        load_plan(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('red_s: [1, 2\n')
    with pytest.raises(PlanFileError, match='not valid YAML'):
        load_plan(bad)
    bad.write_text('- 1\n- 2\n')
    with pytest.raises(PlanFileError, match='mapping'):
        load_plan(bad)


@pytest.mark.parametrize('extension_s', [0.0, 4.0])
def test_offline_documents_match_the_live_generator(extension_s):
    start = 500.0
    live = SpatGenerator(SignalPlan(), ExtensionConfig(red_extension_s=extension_s),
                         GeneratorConfig(), start)
    docs = []
    t, s, k = start, -10.0, 0
    while s < 200.0:
        t, s = start + k * 0.02, -10.0 + 5.0 * k * 0.02
        live.on_odom(OdomSample(t, s, 5.0))
        if k % 5 == 0:
            docs.append(live.document(t))
        k += 1
    fired = live.actuator.fired[0]
    offline = OfflineSpat(SignalPlan(), anchor=live.timeline.anchor,
                          trigger_time=fired.trigger_time, extension_s=extension_s)
    base_rev = docs[-1].revision - offline.document_at(docs[-1].stamp).revision
    checked = 0
    for doc in docs:
        if doc.stamp < live.timeline.anchor:
            continue  # the provisional phase is the node's own business
        expected = offline.document_at(doc.stamp)
        assert doc.groups == expected.groups
        assert doc.revision - base_rev == expected.revision
        checked += 1
    assert checked > 300
    truth = offline.phase_at(live.timeline.anchor + 34.8 + extension_s - 0.1)
    assert truth.state == 'red'
    assert truth.end == pytest.approx(live.timeline.anchor + 34.8 + extension_s)
