"""Recorder configuration: the YAML defaults match the ParamSpec table; QoS adaptation."""
from __future__ import annotations

from pathlib import Path

import yaml
from eco_common.topics import LATCHED, RELIABLE, SENSOR
from eval_recorder.recorder_node import PARAMS, adapted_qos, use_recorder_dds_profile
from eval_recorder.recording import SequenceGaps
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

CONFIG = Path(__file__).parents[1] / 'config'


def test_config_yaml_lists_every_parameter_with_its_default():
    values = yaml.safe_load((CONFIG / 'recorder.yaml').read_text())['eval_recorder'][
        'ros__parameters']
    assert set(values) == {p.name for p in PARAMS}
    for spec in PARAMS:
        assert values[spec.name] == spec.default, spec.name
        assert spec.problem(spec.default) is None, spec.name


def test_subscription_qos_adapts_to_the_offers():
    assert adapted_qos([LATCHED], 10).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert adapted_qos([LATCHED], 10).reliability == ReliabilityPolicy.RELIABLE
    mixed = adapted_qos([RELIABLE, SENSOR], 10)
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT
    assert mixed.durability == DurabilityPolicy.VOLATILE
    assert adapted_qos([RELIABLE, LATCHED], 7).depth == 7


def test_dds_profile_is_only_set_when_nothing_else_is():
    env = {}
    path = use_recorder_dds_profile(env)
    assert path and env['FASTRTPS_DEFAULT_PROFILES_FILE'] == path and Path(path).is_file()
    assert use_recorder_dds_profile({'ECO_RECORDER_DDS_PROFILE': 'off'}) is None
    assert use_recorder_dds_profile({'FASTDDS_DEFAULT_PROFILES_FILE': '/x.xml'}) is None
    assert use_recorder_dds_profile({'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}) is None


def test_sequence_gaps_count_missing_numbers_and_resync():
    gaps = SequenceGaps()
    for seq in (1, 2, 3, 6, 7, None, 10):
        gaps.observe(seq)
    assert gaps.missing == 2 + 2
    gaps.observe(1)           # a new writer: starts again, nothing counted
    gaps.observe(2)
    assert gaps.missing == 4
    gaps.resync()
    gaps.observe(50)
    assert gaps.missing == 4
