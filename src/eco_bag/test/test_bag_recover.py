"""eco-bag recover on files cut the way a SIGKILL or a full disk cuts them (real MCAP files)."""
from __future__ import annotations

import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from eco_bag.bag_reader import RunLoadError, load_run
from eco_bag.bag_recover import TRUNCATED_SUFFIX, recover_bag, salvage
from eco_bag.mcap_bag import BagOptions, BagWriter, TopicInfo
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader as RosbagsReader

N = 3000
TAIL = 1200  # messages of the chunk the kill tears (about 0.9 MB: several zstd/lz4 blocks)


def _killed_bag(tmp_path: Path, compression: str, cut_into_chunk: float) -> tuple[Path, int]:
    """A bag whose writer never closed, cut `cut_into_chunk` of the way into a chunk."""
    live = tmp_path / 'live'
    bag = BagWriter(live, BagOptions(compression=compression, chunk_size=1024 * 1024,
                                     flush_interval_s=0.0),
                    {'eco_card': {'yaml': 'name: x\n', 'name': 'x', 'run_kind': 'resilience'}},
                    [('card.yaml', 'application/yaml', b'name: x\n')], {'eco_card': 'x'})
    bag.add_topic(TopicInfo('/vehicle/odom', 'nav_msgs/msg/Odometry'))
    rng = random.Random(1)

    def write(i):
        odom = Odometry()
        odom.pose.pose.position.x = float(i)
        odom.pose.covariance = [rng.random() for _ in range(36)]  # compresses like real data
        odom.twist.covariance = [rng.random() for _ in range(36)]
        bag.write('/vehicle/odom', serialize_message(odom), 10**18 + i * 10**7, 10**18 + i)
    for i in range(N):
        write(i)
    bag._writer.flush()  # one more complete chunk; the kill then tears the next one
    for i in range(N, N + TAIL):
        write(i)
    bag._writer.flush()
    data = (live / 'run.mcap').read_bytes()
    # where the last chunk starts: cut inside it (no summary, no footer)
    pos, last_chunk = 8, 8
    while pos + 9 <= len(data):
        if data[pos] == 0x06:
            last_chunk = pos
        pos += 9 + int.from_bytes(data[pos + 1:pos + 9], 'little')
    end_of_chunk = last_chunk + 9 + int.from_bytes(data[last_chunk + 1:last_chunk + 9], 'little')
    cut = last_chunk + int((end_of_chunk - last_chunk) * cut_into_chunk)
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'run.mcap').write_bytes(data[:cut])
    shutil.copy(live / 'metadata.yaml', killed / 'metadata.yaml')
    return killed, N + TAIL


def _messages_in_complete_chunks(path: Path) -> int:
    count = 0
    with open(path, 'rb') as handle:
        try:
            for record in StreamReader(handle, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    count += sum(isinstance(r, Message) for r in breakup_chunk(record))
        except Exception:  # noqa: BLE001 - the torn tail
            pass
    return count


@pytest.mark.parametrize('compression', ['none', 'lz4', 'zstd'])
def test_recover_keeps_complete_chunks_and_salvages_the_torn_one(tmp_path, compression):
    killed, written = _killed_bag(tmp_path, compression, cut_into_chunk=0.7)
    with pytest.raises(RunLoadError, match=f'eco-bag recover {killed}'):
        load_run(killed)
    complete = _messages_in_complete_chunks(killed / 'run.mcap')
    assert complete >= N  # everything before the torn chunk
    results = recover_bag(killed)
    assert (killed / f'run.mcap{TRUNCATED_SUFFIX}').is_file()  # the original is kept
    recovered = results[0].messages
    assert results[0].complete_chunks >= 3
    # the torn chunk gave up its first messages too (an uncompressed or streamed prefix)
    assert complete + results[0].partial_chunk_messages == recovered
    assert results[0].partial_chunk_messages > 0
    assert written - recovered < TAIL  # less than the one torn chunk is lost
    with open(killed / 'run.mcap', 'rb') as handle:  # the seeking reader, in full
        reader = make_reader(handle)
        summary = reader.get_summary()
        assert summary.statistics.message_count == recovered
        xs = [m.log_time for _s, _c, m in
              reader.iter_messages()]
        assert xs == sorted(xs) and len(xs) == recovered
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta['eco_card']['name'] == 'x' and 'rosbag2' in meta
        assert [a.name for a in reader.iter_attachments()] == ['card.yaml']
        assert summary.chunk_indexes and summary.chunk_indexes[0].message_index_offsets
    info = yaml.safe_load((killed / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == recovered
    assert info['relative_file_paths'] == ['run.mcap']
    assert info['topics_with_message_count'][0]['message_count'] == recovered
    with RosbagsReader(killed) as reader:  # an independent rosbag2 reader
        assert sum(1 for _ in reader.messages()) == recovered
    # a second run finds nothing to do
    again = recover_bag(killed)
    assert again[0].original is None and again[0].messages == recovered


def test_cut_inside_a_chunk_header_loses_only_that_chunk(tmp_path):
    killed, _written = _killed_bag(tmp_path, 'zstd', cut_into_chunk=0.0001)
    complete = _messages_in_complete_chunks(killed / 'run.mcap')
    found = salvage(killed / 'run.mcap')
    assert len(found.messages) == complete and found.partial_chunk_messages == 0
    assert recover_bag(killed)[0].messages == complete


def test_cli_names_problems_in_one_line(tmp_path):
    bad = tmp_path / 'bad'
    bad.mkdir()
    (bad / 'run.mcap').write_bytes(b'not an mcap at all')
    result = subprocess.run([sys.executable, '-m', 'eco_bag.bag_cli', 'recover', str(bad)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert result.stderr.count('\n') == 1 and 'not an MCAP file' in result.stderr
    result = subprocess.run([sys.executable, '-m', 'eco_bag.bag_cli', 'recover',
                             str(tmp_path / 'nope')], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and 'no such file' in result.stderr
