"""rclpy QoS profiles <-> rosbag2's entries: playback QoS as `ros2 bag play` chooses it,
rosbag2's override file format, and the recorded form of the bench's profiles."""
from __future__ import annotations

import pytest
from eco_bag.qos_yaml import QOS_KEYS, QosYamlError, dump_profiles, load_profiles
from eco_common.topics import LATCHED, RELIABLE, SENSOR
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, ReliabilityPolicy

from eval_recorder import qos_profiles

INF = {'sec': 9223372036, 'nsec': 854775807}


def discovered(reliability='reliable', durability='volatile', **extra) -> dict:
    """An offer as the recorder (and rosbag2) stores it from discovery."""
    entry = {'history': 'unknown', 'depth': 0, 'reliability': reliability,
             'durability': durability, 'deadline': INF, 'lifespan': INF,
             'liveliness': 'automatic', 'liveliness_lease_duration': INF,
             'avoid_ros_namespace_conventions': False}
    entry.update(extra)
    return entry


def test_qos_profiles_round_trip_in_jazzy_form():
    for profile in (SENSOR, RELIABLE, LATCHED):
        entry = qos_profiles.profile_to_dict(profile)
        assert list(entry) == list(QOS_KEYS)
        assert entry['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
        back = qos_profiles.dict_to_profile(load_profiles(dump_profiles([entry]))[0])
        assert (back.reliability, back.durability, back.depth) == \
            (profile.reliability, profile.durability, profile.depth)
    latched = qos_profiles.profile_to_dict(LATCHED)
    assert (latched['reliability'], latched['durability'], latched['history']) == \
        ('reliable', 'transient_local', 'keep_last')


def test_unknown_history_becomes_keep_last_with_the_playback_depth():
    profile, warning = qos_profiles.playback_profile([discovered()], '/planning/trajectory')
    assert warning is None
    assert profile.history == HistoryPolicy.KEEP_LAST
    # reliable and volatile: deep, so a subscriber that stalls loses nothing
    assert profile.depth == qos_profiles.RELIABLE_PLAYBACK_DEPTH == 1000
    assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.durability == DurabilityPolicy.VOLATILE
    for latched_or_lossy in (discovered('reliable', 'transient_local'), discovered('best_effort')):
        other, _ = qos_profiles.playback_profile([latched_or_lossy], '/a')
        assert other.depth == qos_profiles.PLAYBACK_DEPTH == 10  # what a late joiner gets


def test_reliability_and_durability_follow_the_offer_spat_stays_latched():
    spat, _ = qos_profiles.playback_profile([discovered('reliable', 'transient_local')], '/spat')
    assert (spat.reliability, spat.durability) == (ReliabilityPolicy.RELIABLE,
                                                   DurabilityPolicy.TRANSIENT_LOCAL)
    odom, _ = qos_profiles.playback_profile([discovered('best_effort')], '/vehicle/odom')
    assert odom.reliability == ReliabilityPolicy.BEST_EFFORT


def test_durations_stay_unspecified_unless_they_were_set():
    unset, _ = qos_profiles.playback_profile([discovered()], '/a')
    assert unset.deadline.nanoseconds == unset.lifespan.nanoseconds == 0
    assert unset.liveliness_lease_duration.nanoseconds == 0
    assert unset.liveliness == LivelinessPolicy.AUTOMATIC
    rosout, _ = qos_profiles.playback_profile(
        [discovered(durability='transient_local', lifespan={'sec': 10, 'nsec': 0})], '/rosout')
    assert rosout.lifespan.nanoseconds == 10 * 10**9
    legacy = discovered(deadline={'sec': 0x7FFFFFFF, 'nsec': 0xFFFFFFFF})
    assert qos_profiles.dict_to_profile(legacy).deadline.nanoseconds == 0


def test_mixed_offers_fall_back_to_the_default_with_a_reason():
    profile, warning = qos_profiles.playback_profile(
        [discovered('reliable'), discovered('best_effort')], '/x')
    assert (profile.reliability, profile.durability, profile.depth) == \
        (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE,
         qos_profiles.RELIABLE_PLAYBACK_DEPTH)
    assert '2 recorded publishers offered different QoS' in warning
    same, warning = qos_profiles.playback_profile([discovered(), discovered(depth=7)], '/y')
    assert warning is None  # history and depth do not decide matching


def test_no_offer_is_the_default_and_recorded_bench_profiles_round_trip():
    profile, warning = qos_profiles.playback_profile([], '/z')
    assert warning is None and profile.depth == qos_profiles.RELIABLE_PLAYBACK_DEPTH
    for bench in (SENSOR, RELIABLE, LATCHED):
        back, _ = qos_profiles.playback_profile([qos_profiles.profile_to_dict(bench)], '/t')
        assert (back.reliability, back.durability) == (bench.reliability, bench.durability)


def test_pre_jazzy_integer_policies_are_read():
    entry = discovered()
    entry.update(history=1, depth=4, reliability=2, durability=1, liveliness=1)
    profile = qos_profiles.dict_to_profile(entry)
    assert (profile.history, profile.depth, profile.reliability, profile.durability) == \
        (HistoryPolicy.KEEP_LAST, 4, ReliabilityPolicy.BEST_EFFORT,
         DurabilityPolicy.TRANSIENT_LOCAL)


def test_override_file_in_rosbag2_format(tmp_path):
    path = tmp_path / 'overrides.yaml'
    path.write_text('/spat:\n  history: keep_all\n  reliability: reliable\n'
                    '  durability: transient_local\n'
                    '/vehicle/odom:\n  history: keep_last\n  depth: 50\n'
                    '  reliability: reliable\n  deadline:\n    sec: 0\n    nsec: 0\n')
    got = qos_profiles.load_overrides(path)
    assert got['/spat'].history == HistoryPolicy.KEEP_ALL
    assert got['/spat'].durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert (got['/vehicle/odom'].depth, got['/vehicle/odom'].reliability) == \
        (50, ReliabilityPolicy.RELIABLE)


@pytest.mark.parametrize('text, message', [
    ('/a:\n  reliability: sometimes\n', "reliability 'sometimes' is not one of"),
    ('/a:\n  depth: -1\n', 'depth must be a non-negative integer'),
    ('/a:\n  colour: red\n', "unexpected key 'colour'"),
    ('/a:\n  deadline:\n    sec: 1\n', 'deadline must be {sec: S, nsec: N}'),
    ('/a:\n  lifespan:\n    sec: -1\n    nsec: 0\n', 'lifespan may not be negative'),
    ('- /a\n', 'expected a mapping of topic names'),
    ('/a: [\n', 'not valid YAML'),
])
def test_bad_override_files_say_what_is_wrong(tmp_path, text, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(QosYamlError, match=message.replace('[', r'\[')
                       .replace('{', r'\{').replace('}', r'\}')):
        qos_profiles.load_overrides(path)
