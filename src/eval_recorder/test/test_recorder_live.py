"""Live multi-process graph -> eval_recorder_node -> read back with two independent readers."""
from __future__ import annotations

import importlib.util
import os
import pickle
import re
import signal
import time
from pathlib import Path

import pytest
import yaml
from eco_bag.qos_yaml import QOS_KEYS
from mcap.reader import make_reader
from mcap.records import Chunk, Footer, Message
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

HERE = Path(__file__).parent
PUBLISHER = HERE / 'graph_publisher.py'
_spec = importlib.util.spec_from_file_location('graph_publisher', PUBLISHER)
graph_publisher = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(graph_publisher)

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]
BENCH_TOPICS = ['/vehicle/odom', '/vehicle/accel', '/planning/trajectory', '/spat']


def start_recorder(net, out: Path, *extra: str):
    argv = net.python('-m', 'eval_recorder.recorder_node', '--ros-args',
                      '-p', f'output_dir:={out}', *extra)
    proc = net.popen(argv, stdout=open(out.parent / f'{out.name}.log', 'w'),
                     stderr=open(out.parent / f'{out.name}.err', 'w'))
    deadline = time.monotonic() + 30
    while not (out / 'metadata.yaml').exists():
        assert proc.poll() is None, (out.parent / f'{out.name}.err').read_text()
        assert time.monotonic() < deadline, 'recorder did not start'
        time.sleep(0.05)
    return proc


def wait_recorded(out: Path, at_least: int, recorder, timeout: float = 90.0) -> int:
    """Until metadata.yaml (rewritten about once a second) counts `at_least` messages."""
    deadline = time.monotonic() + timeout
    while True:
        count = _metadata_count(out)
        if count >= at_least:
            return count
        assert recorder.poll() is None, (out.parent / f'{out.name}.err').read_text()[-2000:]
        assert time.monotonic() < deadline, f'{count} messages recorded in {timeout:g} s'
        time.sleep(0.1)


def run_publishers(net, groups: list[tuple]):
    procs = [net.popen(net.python(str(PUBLISHER), *map(str, group)), stdout=-1, text=True)
             for group in groups]
    for proc in procs:
        out, _ = proc.communicate(timeout=90)
        assert proc.returncode == 0, out
        assert out.startswith('done'), out
    return procs


def mcap_raw(path: Path) -> dict[str, list[bytes]]:
    found: dict[str, list[bytes]] = {}
    with open(path, 'rb') as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=False):
            assert decoded is not None
            found.setdefault(channel.topic, []).append(bytes(message.data))
    return found


def rosbags_raw(bag_dir: Path) -> tuple[dict[str, list[bytes]], dict[str, int]]:
    found: dict[str, list[bytes]] = {}
    store = get_typestore(Stores.EMPTY)
    with RosbagsReader(bag_dir) as reader:
        for conn in reader.connections:
            # types from the schema text stored in the file, not from a bundled type store
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        counts = {c.topic: c.msgcount for c in reader.connections}
        for conn, _t, raw in reader.messages():
            store.deserialize_cdr(raw, conn.msgtype)
            found.setdefault(conn.topic, []).append(bytes(raw))
    return found, counts


def test_live_graph_recorded_bytes_match_two_readers(isolated_net, tmp_path):
    card = tmp_path / 'card.yaml'
    card.write_text('name: live-test\nrun:\n  kind: robustness\n')
    out = tmp_path / 'bag'
    recorder = start_recorder(isolated_net, out, '-p', f'card_file:={card}',
                              '-p', 'compression:=zstd', '-p', 'flush_interval_s:=0.2')
    time.sleep(1.0)
    dump = tmp_path / 'sent.pickle'
    # 'vehicle' publishes serialize_message bytes as raw messages (and keeps them);
    # 'planning' publishes typed messages through rclpy's own serialization
    run_publishers(isolated_net, [('vehicle', 300, 100.0, dump), ('planning', 30, 10.0)])
    time.sleep(1.0)
    assert isolated_net.stop(recorder, signal.SIGINT, timeout=20) == 0

    sent = pickle.loads(dump.read_bytes())
    by_mcap = mcap_raw(out / 'run.mcap')
    by_rosbags, rosbags_counts = rosbags_raw(out)
    for topic in ('/vehicle/odom', '/vehicle/accel'):
        assert by_mcap[topic] == sent[topic], f'{topic}: recorded bytes differ from sent'
    for topic in ('/planning/trajectory', '/spat'):
        sent_msgs = [graph_publisher.make_message(topic, i) for i in range(30)]
        cls = type(sent_msgs[0])
        assert [deserialize_message(b, cls) for b in by_mcap[topic]] == sent_msgs
    for topic in BENCH_TOPICS:
        assert by_rosbags[topic] == by_mcap[topic]
        assert rosbags_counts[topic] == len(by_mcap[topic])
    assert set(by_mcap) == set(by_rosbags)
    assert sum(map(len, by_mcap.values())) == sum(map(len, by_rosbags.values()))

    # card and parameters travel with the bag
    with open(out / 'run.mcap', 'rb') as handle:
        reader = make_reader(handle)
        attachments = {a.name: a.data for a in reader.iter_attachments()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert attachments['card.yaml'] == card.read_bytes()
    assert yaml.safe_load(metadata['eco_card']['yaml'])['name'] == 'live-test'
    params = yaml.safe_load(metadata['eco_parameters']['yaml'])
    assert params['/eval_recorder']['ros__parameters']['compression'] == 'zstd'
    assert metadata['eco_recorder']['dropped'] == '0'
    assert metadata['eco_recorder']['transport_gaps'] == '0'
    check_structure(out)


def check_structure(bag_dir: Path):
    """Profile, schema names, QoS keys, chunk indexes, metadata.yaml vs the file."""
    meta = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    total = 0
    starts = []
    per_topic: dict[str, int] = {}
    for name in meta['relative_file_paths']:
        with open(bag_dir / name, 'rb') as handle:
            reader = make_reader(handle)
            assert reader.get_header().profile == 'ros2'
            summary = reader.get_summary()
            for schema in summary.schemas.values():
                assert re.fullmatch(r'[A-Za-z]\w*/msg/[A-Za-z]\w*', schema.name), schema.name
                assert schema.encoding == 'ros2msg' and schema.data
            for channel in summary.channels.values():
                assert channel.message_encoding == 'cdr'
                assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
                profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
                assert profiles, channel.topic
                for profile in profiles:
                    assert set(profile) == set(QOS_KEYS), channel.topic
                n = summary.statistics.channel_message_counts.get(channel.id, 0)
                per_topic[channel.topic] = per_topic.get(channel.topic, 0) + n
            assert summary.chunk_indexes[0].message_index_offsets, 'first chunk has no messages'
            assert summary.chunk_indexes[0].message_index_length > 0
            total += summary.statistics.message_count
            starts.append(summary.statistics.message_start_time)
    assert meta['message_count'] == total
    assert meta['starting_time']['nanoseconds_since_epoch'] == min(starts)
    listed = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert listed == per_topic


def _linear_records(path: Path):
    records, error = [], None
    with open(path, 'rb') as handle:
        try:
            for record in StreamReader(handle, emit_chunks=True).records:
                records.append(record)
        except Exception as err:  # noqa: BLE001 - the torn tail is what we look at
            error = err
    return records, error


def test_sigterm_leaves_valid_footer(isolated_net, tmp_path):
    out = tmp_path / 'term'
    recorder = start_recorder(isolated_net, out, '-p', 'topics:=[/vehicle/odom]',
                              '-p', 'chunk_size:=8192')
    time.sleep(1.0)
    run_publishers(isolated_net, [('odom', 200, 200.0)])
    assert isolated_net.stop(recorder, signal.SIGTERM, timeout=20) == 0
    records, error = _linear_records(out / 'run.mcap')
    assert error is None
    assert isinstance(records[-1], Footer)
    with open(out / 'run.mcap', 'rb') as handle:
        assert make_reader(handle).get_summary().statistics.message_count == 200
    check_structure(out)


def test_sigkill_loses_at_most_the_open_chunk(isolated_net, tmp_path):
    out = tmp_path / 'kill'
    chunk_size = 16384
    recorder = start_recorder(isolated_net, out, '-p', 'topics:=[/vehicle/odom]',
                              '-p', f'chunk_size:={chunk_size}', '-p', 'flush_interval_s:=0.0')
    time.sleep(1.0)
    publisher = isolated_net.popen(isolated_net.python(str(PUBLISHER), 'odom', '100000',
                                                       '500'))
    wait_recorded(out, 200, recorder)  # complete chunks of ~20 messages each
    isolated_net.stop(recorder, signal.SIGKILL)
    isolated_net.stop(publisher, signal.SIGINT)
    path = out / 'run.mcap'
    records, _error = _linear_records(path)
    chunks = [r for r in records if isinstance(r, Chunk)]
    assert len(chunks) >= 3, 'expected several closed chunks before the kill'
    assert not any(isinstance(r, Footer) for r in records)
    # everything before the torn tail is intact: all closed chunks decode, and what is lost
    # is less than one chunk of data
    from mcap.stream_reader import breakup_chunk
    indices = []
    for chunk in chunks:
        for rec in breakup_chunk(chunk, validate_crc=True):
            if isinstance(rec, Message):
                indices.append(round((_odom_x(rec.data) + 10.0) / 0.05))
    assert indices == list(range(len(indices))), 'recovered messages are not a gap-free prefix'
    assert path.stat().st_size - _end_of_complete_records(path) < chunk_size + 4096


def _odom_x(data: bytes) -> float:
    from eco_bag.fast_cdr import odometry
    return odometry(data)[1]


def _end_of_complete_records(path: Path) -> int:
    """Offset after the last whole record (opcode u8 + length u64 + body)."""
    data = path.read_bytes()
    pos = 8  # magic
    while pos + 9 <= len(data):
        length = int.from_bytes(data[pos + 1:pos + 9], 'little')
        if pos + 9 + length > len(data):
            break
        pos += 9 + length
    return pos


def _metadata_count(bag_dir: Path) -> int:
    return yaml.safe_load((bag_dir / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['message_count']


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_second_signal_50_ms_later_still_leaves_an_indexed_bag(isolated_net, tmp_path, sig):
    """A terminal Ctrl-C to the group plus launch's own SIGINT: the second lands in close()."""
    out = tmp_path / 'twice'
    recorder = start_recorder(isolated_net, out, '-p', 'topics:=[/vehicle/odom]',
                              '-p', 'can_log:=true', '-p', 'can_interface:=udp_multicast')
    publisher = isolated_net.popen(isolated_net.python(str(PUBLISHER), 'odom', '100000',
                                                       '500'))
    wait_recorded(out, 250, recorder)  # not a fixed time: a busy host takes longer to match
    os.killpg(recorder.pid, sig)
    time.sleep(0.05)
    os.killpg(recorder.pid, sig)
    assert recorder.wait(30) == 0, (out.parent / f'{out.name}.err').read_text()[-2000:]
    isolated_net.stop(publisher, signal.SIGINT)
    with open(out / 'run.mcap', 'rb') as handle:  # the seeking (indexed) reader
        reader = make_reader(handle)
        summary = reader.get_summary()
        count = summary.statistics.message_count
        assert count > 200
        assert sum(1 for _ in reader.iter_messages()) == count
    assert _metadata_count(out) == count
    check_structure(out)


def test_metadata_yaml_counts_complete_chunks_while_recording(isolated_net, tmp_path):
    """SIGKILL: metadata.yaml still lists run.mcap with what its complete chunks hold."""
    out = tmp_path / 'live-meta'
    recorder = start_recorder(isolated_net, out, '-p', 'topics:=[/vehicle/odom]',
                              '-p', 'flush_interval_s:=0.2')
    publisher = isolated_net.popen(isolated_net.python(str(PUBLISHER), 'odom', '100000',
                                                       '200'))
    wait_recorded(out, 300, recorder)  # a few metadata.yaml rewrites into the recording
    isolated_net.stop(recorder, signal.SIGKILL)
    isolated_net.stop(publisher, signal.SIGINT)
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['relative_file_paths'] == ['run.mcap']
    records, _error = _linear_records(out / 'run.mcap')
    from mcap.stream_reader import breakup_chunk
    on_disk = sum(isinstance(r, Message) for c in records if isinstance(c, Chunk)
                  for r in breakup_chunk(c))
    # rewritten at most once a second: at most ~1.2 s of messages behind the file
    assert on_disk - 300 <= meta['message_count'] <= on_disk and meta['message_count'] > 0
