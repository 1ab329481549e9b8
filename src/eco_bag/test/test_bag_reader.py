"""The one reader: CDR fast paths and the schema decoder against rclpy's deserializer, the
summary and completeness check, recorded QoS offers, and the bag check (real MCAP files)."""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eco_bag.bag_check import check_mcap, find_bag
from eco_bag.bag_reader import (
    RawMessage,
    RunLoadError,
    channel_offers,
    decode,
    is_complete,
    load_run,
    read_raw,
    read_summary,
)
from eco_bag.mcap_bag import BagOptions, BagWriter, TopicInfo
from eco_common.plan_msg import msg_to_trajectory, trajectory_to_msg
from eco_common.time_util import to_time_msg
from eco_common.trajectory import Trajectory
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import String

from eco_bag import fast_cdr, qos_yaml

OFFER = {'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
         'durability': 'transient_local', 'deadline': qos_yaml.duration_dict(0),
         'lifespan': qos_yaml.duration_dict(0), 'liveliness': 'automatic',
         'liveliness_lease_duration': qos_yaml.duration_dict(0),
         'avoid_ros_namespace_conventions': False}


def test_fast_cdr_matches_rclpy_and_msg_conversion():
    for n in (1, 2, 7, 200):
        t = 50.0 + np.arange(n) * 0.1
        plan = Trajectory.from_arrays(t, np.linspace(0, 9, n), np.linspace(3, 4, n),
                                      np.linspace(-1, 1, n), 50.0)
        msg = trajectory_to_msg(plan)
        stamp, names, t_rel, s, v, a = fast_cdr.joint_trajectory(serialize_message(msg))
        ref = msg_to_trajectory(msg)
        assert names == ['s'] and stamp == ref.stamp
        assert np.array_equal(stamp + t_rel, ref.t) and np.array_equal(s, ref.s)
        assert np.array_equal(v, ref.v) and np.array_equal(a, ref.a)
    msg = trajectory_to_msg(plan)
    msg.points[3].velocities = []             # general path: a point without velocity
    msg.points[4].effort = [1.0, 2.0]
    _stamp, _names, _t, s, v, a = fast_cdr.joint_trajectory(serialize_message(msg))
    assert np.isnan(v[3]) and np.array_equal(s, plan.s) and np.array_equal(a, plan.a)
    assert np.array_equal(np.delete(v, 3), np.delete(plan.v, 3))
    with pytest.raises(ValueError, match='NaN'):
        msg_to_trajectory(msg)  # the shared conversion rejects such a plan; so does the reader
    odom = Odometry()
    odom.header.stamp = to_time_msg(12.25)
    odom.header.frame_id = 'approach'
    odom.child_frame_id = 'base_link'
    odom.pose.pose.position.x = 3.5
    odom.twist.twist.linear.x = 7.25
    assert fast_cdr.odometry(serialize_message(odom)) == (12.25, 3.5, 7.25)
    acc = AccelStamped()
    acc.header.stamp = to_time_msg(1.5)
    acc.accel.linear.x = -0.75
    assert fast_cdr.accel_stamped(serialize_message(acc)) == (1.5, -0.75)
    with pytest.raises(fast_cdr.CdrError):
        fast_cdr.odometry(b'\x00\x01\x00\x00\x01')


def test_non_ros2_profile_is_refused(tmp_path):
    from mcap.writer import Writer
    path = tmp_path / 'plain.mcap'
    with open(path, 'wb') as handle:
        writer = Writer(handle)
        writer.start(profile='ros1', library='test')
        writer.finish()
    with pytest.raises(RunLoadError, match="profile 'ros1'"):
        load_run(path)
    assert check_mcap(path).problems == ["profile is 'ros1', not ros2"]


def _status(i: int) -> DiagnosticArray:
    arr = DiagnosticArray()
    arr.header.stamp = to_time_msg(1000.0 + i * 0.1 + 1e-9 * i)
    arr.header.frame_id = 'ä-frame'
    arr.status = [DiagnosticStatus(level=DiagnosticStatus.WARN, name='eco_planner: planner',
                                   message=f'cycle {i} – ok', hardware_id='',
                                   values=[KeyValue(key='solve_ms', value=f'{i * 0.37:.6g}'),
                                           KeyValue(key='status', value='ok')]),
                  DiagnosticStatus(name='empty')]
    return arr


def _diag(arr) -> tuple:
    return ((arr.header.stamp.sec, arr.header.stamp.nanosec, arr.header.frame_id),
            [(int(s.level if isinstance(s.level, int) else ord(s.level)), s.name, s.message,
              s.hardware_id, [(kv.key, kv.value) for kv in s.values]) for s in arr.status])


def _bag(directory, n: int = 300) -> list[bytes]:
    bag = BagWriter(directory, BagOptions(chunk_size=4096, flush_interval_s=0.0))
    bag.add_topic(TopicInfo('/spat', 'std_msgs/msg/String', (OFFER,)))
    bag.add_topic(TopicInfo('/planning/status', 'diagnostic_msgs/msg/DiagnosticArray'))
    bag.add_topic(TopicInfo('/vehicle/odom', 'nav_msgs/msg/Odometry'))
    sent = []
    for i in range(n):
        t = 10**18 + i * 10**7
        spat = serialize_message(String(data=f'{{"doc": {i}, "name": "Ünter den Linden"}}'))
        status = serialize_message(_status(i))
        odom = Odometry()
        odom.pose.pose.position.x = i * 0.1
        bag.write('/spat', spat, t, t)
        bag.write('/planning/status', status, t + 1, t + 1)
        bag.write('/vehicle/odom', serialize_message(odom), t + 2, t + 2)
        sent += [spat, status]
    bag.close()
    return sent


def test_decode_from_the_stored_schema_gives_what_rclpy_gives(tmp_path):
    _bag(tmp_path / 'bag')
    messages, _meta, torn = read_raw(tmp_path / 'bag' / 'run.mcap',
                                     topics=['/spat', '/planning/status'])
    assert not torn and len(messages) == 600
    assert {m.topic for m in messages} == {'/spat', '/planning/status'}
    for m in messages:
        got = decode(m)
        if m.topic == '/spat':
            assert got.data == deserialize_message(m.data, String).data
        else:
            assert _diag(got) == _diag(deserialize_message(m.data, DiagnosticArray))
    # a message made in memory (no stored schema) decodes by its installed definition
    bare = RawMessage('/spat', 'std_msgs/msg/String', 0, 0, serialize_message(String(data='x')))
    assert decode(bare).data == 'x'
    with pytest.raises(RunLoadError, match='undecodable message'):
        decode(RawMessage('/spat', 'std_msgs/msg/String', 5, 5, b'\x00\x01\x00\x00\xff\xff'))


def test_summary_completeness_offers_and_bag_check_on_complete_and_torn_files(tmp_path):
    _bag(tmp_path / 'bag')
    path = tmp_path / 'bag' / 'run.mcap'
    summary = read_summary(path)
    assert summary.complete and summary.reason == '' and summary.profile == 'ros2'
    assert summary.message_count == 900
    assert summary.topic_counts == {'/spat': 300, '/planning/status': 300, '/vehicle/odom': 300}
    assert summary.start_ns == 10**18 and summary.end_ns == 10**18 + 299 * 10**7 + 2
    assert is_complete(path)
    assert channel_offers(path) == {'/spat': [OFFER], '/planning/status': [],
                                    '/vehicle/odom': []}
    info = check_mcap(path, ('/spat', '/vehicle/odom'))
    assert info.ok and info.messages == 900 and info.topics['/spat'] == 300
    assert check_mcap(path, ('/vehicle/accel',)).problems == ['no messages on /vehicle/accel']
    assert find_bag(tmp_path / 'bag') == path

    torn_dir = tmp_path / 'torn'
    torn_dir.mkdir()
    data = path.read_bytes()
    (torn_dir / 'run_1.mcap').write_bytes(data[:len(data) * 2 // 3])
    torn = torn_dir / 'run_1.mcap'
    assert not is_complete(torn) and not is_complete(tmp_path / 'nope.mcap')
    partial = read_summary(torn)
    assert not partial.complete and partial.reason
    assert 0 < partial.topic_counts['/spat'] < 300
    assert channel_offers(torn)['/spat'] == [OFFER]  # channels read record by record
    torn_check = check_mcap(torn)
    assert 'not finalised' in torn_check.problems[0]
    assert torn_check.messages == partial.message_count > 0  # its readable chunks, not 0
    assert find_bag(torn_dir) == torn
    assert check_mcap(tmp_path / 'missing.mcap').problems == ['missing']
    with pytest.raises(RunLoadError, match='truncated MCAP'):
        read_raw(torn)
    messages, _meta, was_torn = read_raw(torn, allow_truncated=True, topics=['/vehicle/odom'])
    assert was_torn and {m.topic for m in messages} == {'/vehicle/odom'}
    assert len(messages) == partial.topic_counts['/vehicle/odom']
