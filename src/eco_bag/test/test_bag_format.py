"""Definitions, hashes, QoS YAML and the bag writer: structure, splitting, compression.

The files are read back with independent readers (mcap + mcap-ros2-support, rosbags).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from eco_bag.mcap_bag import BagError, BagOptions, BagWriter, TopicInfo
from eco_bag.msg_definitions import (
    SEPARATOR,
    DefinitionError,
    message_definition,
    rihs01,
)
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from std_msgs.msg import String

from eco_bag import qos_yaml

TYPES = ['nav_msgs/msg/Odometry', 'geometry_msgs/msg/AccelStamped',
         'trajectory_msgs/msg/JointTrajectory', 'diagnostic_msgs/msg/DiagnosticArray',
         'std_msgs/msg/String', 'rosgraph_msgs/msg/Clock', 'rcl_interfaces/msg/Log']


@pytest.mark.parametrize('type_name', TYPES)
def test_type_hash_matches_the_shipped_description(type_name):
    pkg, _, name = type_name.split('/')
    doc = json.loads((Path(get_package_share_directory(pkg)) / 'msg' / f'{name}.json').read_text())
    shipped = {h['type_name']: h['hash_string'] for h in doc['type_hashes']}
    assert rihs01(doc['type_description_msg']) == shipped[type_name]
    assert message_definition(type_name).type_hash == shipped[type_name]


def test_concatenated_definition_layout():
    text = message_definition('nav_msgs/msg/Odometry').text
    share = Path(get_package_share_directory('nav_msgs'))
    assert text.startswith((share / 'msg' / 'Odometry.msg').read_text())
    sections = re.findall(rf'\n{SEPARATOR}\nMSG: (\S+)\n', text)
    assert sections[:2] == ['geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose']
    assert 'std_msgs/Header' in sections and 'builtin_interfaces/Time' in sections
    assert len(sections) == len(set(sections)), 'a nested type appears twice'
    # both independent parsers accept the text
    types = get_types_from_msg(text, 'nav_msgs/msg/Odometry')
    assert 'geometry_msgs/msg/TwistWithCovariance' in types


def test_unknown_type_is_a_clear_error():
    with pytest.raises(DefinitionError, match='not in the ament index'):
        message_definition('no_such_pkg/msg/Thing')
    with pytest.raises(DefinitionError, match='pkg/msg/Type'):
        message_definition('not a type')


INF = qos_yaml.duration_dict(0)


def offer(reliability: str, durability: str, depth: int) -> dict:
    """A Jazzy offered_qos_profiles entry (what eval_recorder.qos_profiles makes of a QoS)."""
    return {'history': 'keep_last', 'depth': depth, 'reliability': reliability,
            'durability': durability, 'deadline': INF, 'lifespan': INF,
            'liveliness': 'automatic', 'liveliness_lease_duration': INF,
            'avoid_ros_namespace_conventions': False}


SENSOR = offer('best_effort', 'volatile', 5)
LATCHED = offer('reliable', 'transient_local', 5)


def test_qos_profiles_round_trip_in_jazzy_form():
    assert INF == {'sec': 9223372036, 'nsec': 854775807}
    assert qos_yaml.duration_dict(2 * 10**9 + 5) == {'sec': 2, 'nsec': 5}
    for entry in (SENSOR, LATCHED, offer('reliable', 'volatile', 10)):
        text = qos_yaml.dump_profiles([entry])
        assert text.index('history') < text.index('depth') < text.index('reliability')
        assert qos_yaml.load_profiles(text) == [entry]
    assert qos_yaml.dump_profiles([]) == '' and qos_yaml.load_profiles('') == []
    with pytest.raises(qos_yaml.QosYamlError, match='not a YAML sequence'):
        qos_yaml.load_profiles('history: keep_last\n')
    assert qos_yaml.duration_ns({'sec': 1, 'nsec': 5}, 'deadline', 'x') == 10**9 + 5
    assert qos_yaml.duration_ns(INF, 'deadline', 'x') == 0  # infinite: unspecified
    assert qos_yaml.duration_ns({'sec': 0x7FFFFFFF, 'nsec': 0xFFFFFFFF}, 'deadline', 'x') == 0


def _write_bag(directory: Path, n: int = 400, **options) -> BagWriter:
    bag = BagWriter(directory, BagOptions(**options), {'eco_card': {'yaml': 'name: x\n'}},
                    [('card.yaml', 'application/yaml', b'name: x\n')])
    bag.add_topic(TopicInfo('/vehicle/odom', 'nav_msgs/msg/Odometry',
                            (SENSOR,)))
    bag.add_topic(TopicInfo('/spat', 'std_msgs/msg/String', (LATCHED,)))
    t0 = 1_700_000_000_000_000_000
    for i in range(n):
        odom = Odometry()
        odom.pose.pose.position.x = float(i)
        bag.write('/vehicle/odom', serialize_message(odom), t0 + i * 10_000_000,
                  t0 + i * 10_000_000 - 1000)
        if i % 10 == 0:
            bag.write('/spat', serialize_message(String(data=f'doc {i}')), t0 + i * 10_000_000,
                      t0 + i * 10_000_000)
    bag.close()
    return bag


@pytest.mark.parametrize('compression', ['none', 'lz4', 'zstd'])
def test_bag_structure_and_both_readers(tmp_path, compression):
    bag = _write_bag(tmp_path / 'bag', compression=compression, chunk_size=8192)
    path = tmp_path / 'bag' / 'run.mcap'
    with open(path, 'rb') as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 440
        assert len(summary.chunk_indexes) > 3
        assert summary.chunk_indexes[0].message_index_offsets
        assert {c.compression for c in summary.chunk_indexes} == \
            {'' if compression == 'none' else compression}
        names = {s.name for s in summary.schemas.values()}
        assert names == {'nav_msgs/msg/Odometry', 'std_msgs/msg/String'}
        xs = [m.pose.pose.position.x for _s, c, _m, m in reader.iter_decoded_messages()
              if c.topic == '/vehicle/odom']
        assert xs == [float(i) for i in range(400)]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        rosbag2 = yaml.safe_load(meta['rosbag2']['serialized_metadata'])
        assert rosbag2['version'] == 9 and meta['rosbag2']['ROS_DISTRO'] == 'jazzy'
        assert [a.name for a in reader.iter_attachments()] == ['card.yaml']
        first = next(reader.iter_messages())[2]
        assert first.publish_time == first.log_time - 1000
    store = get_typestore(Stores.EMPTY)
    with RosbagsReader(tmp_path / 'bag') as reader:
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        spat = [store.deserialize_cdr(raw, c.msgtype).data for c, _t, raw in reader.messages()
                if c.topic == '/spat']
    assert spat == [f'doc {i}' for i in range(0, 400, 10)]
    assert bag.message_count == 440


def test_split_by_size_lists_every_closed_file(tmp_path):
    bag = _write_bag(tmp_path / 'bag', n=2000, chunk_size=16384, max_bag_size_bytes=200_000)
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert len(bag.files) >= 3
    assert info['relative_file_paths'] == bag.files
    assert info['message_count'] == 2200 == sum(f['message_count'] for f in info['files'])
    for f in info['files']:
        with open(tmp_path / 'bag' / f['path'], 'rb') as handle:
            stats = make_reader(handle).get_summary().statistics
        assert stats.message_count == f['message_count']
        assert stats.message_start_time == f['starting_time']['nanoseconds_since_epoch']
        # every file is self-contained
    with RosbagsReader(tmp_path / 'bag') as reader:
        assert sum(1 for _ in reader.messages()) == 2200
    assert not list((tmp_path / 'bag').glob('.*.tmp')), 'temporary metadata file left behind'


def test_split_by_duration(tmp_path):
    bag = _write_bag(tmp_path / 'bag', n=1000, max_bag_duration_s=3.0)
    assert bag.files == ['run.mcap', 'run_1.mcap', 'run_2.mcap', 'run_3.mcap']


def _listed(bag_dir: Path) -> dict:
    return yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def test_metadata_yaml_stays_true_while_recording(tmp_path):
    """Closed files, plus the open file with the messages of its complete chunks only."""
    bag = BagWriter(tmp_path / 'bag', BagOptions(chunk_size=4096, flush_interval_s=0.0,
                                                 metadata_interval_s=0.0))
    bag.add_topic(TopicInfo('/spat', 'std_msgs/msg/String'))
    assert _listed(tmp_path / 'bag')['files'][0]['message_count'] == 0
    for i in range(1000):
        bag.write('/spat', serialize_message(String(data='x' * 40)), i * 1000, i * 1000)
    bag.flush_if_due()  # writes metadata.yaml (interval 0), no chunk flush (flush interval 0)
    info = _listed(tmp_path / 'bag')
    durable = bag.durable_message_count
    assert 0 < durable < 1000  # the open chunk is not on disk yet, and is not counted
    assert info['message_count'] == durable == info['files'][0]['message_count']
    assert info['relative_file_paths'] == ['run.mcap']
    assert info['topics_with_message_count'][0]['message_count'] == durable
    # exactly that many messages are in the complete chunks of the file on disk
    from mcap.exceptions import EndOfFile
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk
    found = 0
    with open(tmp_path / 'bag' / 'run.mcap', 'rb') as handle:
        try:
            for record in StreamReader(handle, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    found += sum(isinstance(r, Message) for r in breakup_chunk(record))
        except EndOfFile:
            pass  # no footer yet: the file is still being written
    assert found == durable
    bag.close()
    assert _listed(tmp_path / 'bag')['message_count'] == 1000


def test_bad_options_and_unknown_topics_are_refused(tmp_path):
    with pytest.raises(BagError, match='compression'):
        BagOptions(compression='gzip')
    bag = BagWriter(tmp_path / 'bag')
    with pytest.raises(BagError, match='not added'):
        bag.write('/nope', b'\x00\x01\x00\x00', 1, 1)
    bag.close()
