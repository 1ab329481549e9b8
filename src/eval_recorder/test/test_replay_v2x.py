"""eco-replay --v2x-to: a recorded V2X chain re-drives a real v2x_bridge_node.

The bag comes from a real run of the v2x-spatem card (eco-run, time limit cut short: the
outcome does not matter, only the chain's recording). A v2x_bridge_node is started with the
recording's own bridge parameters (a params file; use_sim_time, another port), eco-replay
sends it the recorded /v2x/raw datagrams with --clock, and an eval_recorder_node records
what the re-driven bridge publishes. Everything runs as separate processes in a private
network namespace.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from eco_bag.bag_reader import read_raw
from eco_common.spat_codec import SpatDocument
from eco_common.spat_codec import decode as decode_spat
from eco_common.v2x_raw import RawDatagram, parse_label
from eco_isolation import IsolatedNetwork, record_card_run
from eval_recorder.replay import main as replay_main
from rclpy.serialization import deserialize_message
from std_msgs.msg import String, UInt8MultiArray

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

CARD = Path(__file__).resolve().parents[2] / 'eco_bringup' / 'config' / 'cards' / \
    'v2x-spatem.yaml'
PORT = 4411                 # not the recorded 4400: the datagrams go where --v2x-to says
TOPICS = ('/spat', '/v2x/raw', '/v2x/status')
SHIFT_BOUND_S = 0.05        # the bridges' clock corrections differ by at most this
COUNT_TOLERANCE = 2         # documents that one bridge published and the other did not
START_DOCUMENTS = 10        # the bridges' start (1 s of SPaT): where they may differ


def record_v2x_run(run_dir: Path) -> Path:
    """A short real run of the v2x-spatem card (RSU -> UDP -> bridge -> /spat), recorded."""
    result = record_card_run(CARD, run_dir, 'run.limits.time_s=10',
                             'planner.plugin=analytical')
    # any outcome: a time limit this short ends the drive before the stop line
    assert (run_dir / 'run.mcap').is_file(), result.stdout[-3000:] + result.stderr[-2000:]
    return run_dir


@pytest.fixture(scope='module')
def v2x_run(tmp_path_factory) -> Path:
    return record_v2x_run(tmp_path_factory.mktemp('v2x') / 'run')


def bag_messages(path: Path) -> dict[str, list]:
    out: dict[str, list] = {topic: [] for topic in TOPICS}
    for m in read_raw(path, topics=TOPICS)[0]:
        out[m.topic].append(m)
    return out


def datagrams(messages) -> list[RawDatagram]:
    found = []
    for m in messages:
        msg = deserialize_message(m.data, UInt8MultiArray)
        found.append(parse_label(msg.layout.dim[0].label, bytes(msg.data)))
    return found


def spat_texts(messages) -> list[str]:
    return [deserialize_message(m.data, String).data for m in messages]


def last_status(messages) -> dict:
    return json.loads(deserialize_message(messages[-1].data, String).data)


def bridge_parameters(path: Path) -> dict:
    """v2x_bridge_node's parameters as the recording stores them."""
    with open(path, 'rb') as handle:
        from mcap.reader import make_reader
        meta = {m.name: m.metadata for m in make_reader(handle).iter_metadata()}
    return dict(yaml.safe_load(meta['eco_parameters']['yaml'])['v2x_bridge'])


def times(doc: SpatDocument) -> list[float]:
    return [doc.stamp] + [t for g in doc.groups for e in g.events
                          for t in (e.start, e.min_end, e.max_end, e.likely_end)]


def shape(doc: SpatDocument) -> tuple:
    """Everything of a document but its revision and its times."""
    return (doc.intersection_id, doc.stop_line, doc.source,
            tuple((g.id, tuple(e.state for e in g.events)) for g in doc.groups))


def moved_alike(recorded: SpatDocument, new: SpatDocument, revisions: int,
                shift: float) -> bool:
    """`new` is `recorded` with `revisions` more revisions and every time moved by `shift`."""
    return shape(new) == shape(recorded) and new.revision - recorded.revision == revisions \
        and all(abs((b - a) - shift) < 1e-5 for a, b in zip(times(recorded), times(new),
                                                            strict=True))


def common_tail(recorded: list[SpatDocument], new: list[SpatDocument], revisions: int,
                shift: float) -> int:
    """How many documents both sequences end with, each the other moved alike."""
    count = 0
    for a, b in zip(reversed(recorded), reversed(new), strict=False):
        if not moved_alike(a, b, revisions, shift):
            break
        count += 1
    return count


def not_in_bag(status_messages, datagrams_in_bag: list[RawDatagram]) -> int:
    """Datagrams the recorded bridge had (its last /v2x/status counts them) that the bag
    lacks: those it published on /v2x/raw before the recorder had matched it."""
    last = status_messages[-1]
    counted = json.loads(deserialize_message(last.data, String).data)['datagrams']
    return max(0, counted - sum(1 for d in datagrams_in_bag if d.receive_ns <= last.log_time_ns))


def wait_until(check, timeout: float, what: str, proc=None, log: Path | None = None):
    deadline = time.monotonic() + timeout
    while not check():
        if proc is not None and proc.poll() is not None:
            pytest.fail(f'{what}: the process exited ({proc.returncode}): '
                        + (log.read_text()[-2000:] if log else ''))
        assert time.monotonic() < deadline, what + (
            (': ' + log.read_text()[-2000:]) if log else '')
        time.sleep(0.1)


def recorded_count(bag_dir: Path, topic: str) -> int:
    """What the recorder's metadata.yaml (rewritten about once a second) counts on topic."""
    try:
        info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())
    except (OSError, yaml.YAMLError):
        return 0
    topics = info['rosbag2_bagfile_information'].get('topics_with_message_count') or []
    return sum(t['message_count'] for t in topics if t['topic_metadata']['name'] == topic)


def test_bad_input_is_one_line_and_exit_2(v2x_run, tmp_path, capsys):
    from eval_recorder.synthetic import cruise, write_synthetic_run
    for bad in ('localhost', '127.0.0.1:', '127.0.0.1:http', '127.0.0.1:70000', ':4400'):
        assert replay_main([str(v2x_run), '--v2x-to', bad]) == 2
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and 'expected HOST:PORT' in err, err
    plain = write_synthetic_run(tmp_path / 'plain', duration=1.0, reference=cruise(8.0))
    assert replay_main([str(plain), '--v2x-to', '127.0.0.1:4400']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'no /v2x/raw datagrams' in err, err
    assert 'Traceback' not in err


def test_the_recorded_datagrams_re_drive_a_bridge_to_the_recorded_spat(v2x_run, tmp_path):
    """The re-driven bridge publishes the recorded documents.

    What must match exactly: the datagrams (the re-driven bridge's /v2x/raw holds the
    recorded bytes, in order, every one); and so everything the documents take from them:
    intersection, groups, phase states, stop line, source and the revisions (the message's
    MsgCount unwrapped, plus one for each step of the clock correction, which must step
    alike), and each document's times as the message gives them.

    What cannot: the receive times, and what follows from them. The re-driven bridge stamps
    a datagram with its clock when it reads it: the /clock eco-replay last sent, which is
    the recorded receive time (set V2X_CLOCK_LEAD_S before the datagram goes) unless the
    bridge reads the datagram late, behind on the ones before it, as in the burst of queued
    datagrams its start leaves in every recording. The clock offset (the lower envelope of
    receive minus message time) and so the applied correction are measured from those
    stamps: they differ from the recorded bridge's, most at the start, where the correction
    still steps (each step a revision the bridge adds, and a stamp that can go back: one
    document refused as spat_stamp_back). So: the counts agree within COUNT_TOLERANCE; the
    first START_DOCUMENTS documents may differ; every later one is the recorded one, its
    revision included, with every time moved by one amount, the difference of the two
    bridges' corrections (as their last /v2x/status reports them, after as many steps), at
    most SHIFT_BOUND_S (the correction's own step). The JSON equal byte for byte only if the
    corrections happen to be equal; the test counts those and does not require them. (The
    bag also lacks the datagrams the bridge got before the recorder had matched /v2x/raw,
    which is volatile: the recorded bridge's state at the bag's first datagram may already
    differ from a fresh one's.)

    The bridge decodes its first SPATEM only once pycrate's SPATEM module is loaded (on the
    first datagram, ~0.1-0.3 s): the datagrams that queue meanwhile are stamped late. The
    recording shows that start (its first datagrams arrive in a burst); re-driven, a cold
    bridge would delay that burst a second time, so it is warmed first with the recorded
    first datagram plus one byte, which loads the decoder and is refused as trailing bytes
    before it touches the receiver's state.
    """
    source = bag_messages(v2x_run / 'run.mcap')
    sent = datagrams(source['/v2x/raw'])
    recorded = spat_texts(source['/spat'])
    assert len(sent) >= 50 and len(recorded) >= 50, (len(sent), len(recorded))

    params = bridge_parameters(v2x_run / 'run.mcap')
    params.update(port=PORT, use_sim_time=True)
    params_file = tmp_path / 'bridge.yaml'
    params_file.write_text(yaml.safe_dump({'v2x_bridge': {'ros__parameters': params}}))
    out = tmp_path / 'again'
    net = IsolatedNetwork()
    try:
        rec_log = tmp_path / 'recorder.log'
        recorder = net.popen([sys.executable, '-m', 'eval_recorder.recorder_node', '--ros-args',
                              '-p', f'output_dir:={out}', '-p', f'topics:=[{",".join(TOPICS)}]'],
                             stdout=open(rec_log, 'w'), stderr=subprocess.STDOUT)
        wait_until(lambda: (out / 'metadata.yaml').exists(), 30, 'recorder start', recorder,
                   rec_log)
        bridge_log = tmp_path / 'bridge.log'
        bridge = net.popen([sys.executable, '-m', 'v2x_bridge.node', '--ros-args',
                            '--params-file', str(params_file)],
                           stdout=open(bridge_log, 'w'), stderr=subprocess.STDOUT)
        wait_until(lambda: f'udp 127.0.0.1:{PORT}' in bridge_log.read_text(), 30,
                   'bridge start', bridge, bridge_log)
        warm = sent[0].data + b'\x00'

        def warm_up() -> bool:  # until the recorder has it: /v2x/raw has matched
            if recorded_count(out, '/v2x/raw') >= 1:
                return True
            net.run([sys.executable, '-c', 'import socket, sys; socket.socket(socket.AF_INET, '
                     f'socket.SOCK_DGRAM).sendto(bytes.fromhex(sys.argv[1]), '
                     f'("127.0.0.1", {PORT}))', warm.hex()], timeout=30).check_returncode()
            time.sleep(0.9)
            return False
        wait_until(warm_up, 60, 'the warm-up datagram never reached the recorder', bridge,
                   bridge_log)

        result = net.run([sys.executable, '-m', 'eval_recorder.replay', str(v2x_run),
                          '--topics', '/v2x/raw', '--clock', '--rate', '2',
                          '--v2x-to', f'127.0.0.1:{PORT}'], timeout=180)
        assert result.returncode == 0, result.stderr[-3000:]
        assert 'Traceback' not in result.stderr
        line = [x for x in result.stderr.splitlines() if '--v2x-to' in x]
        assert len(line) == 1 and f'{len(sent)} recorded /v2x/raw datagrams' in line[0] and \
            'recorded /spat and /v2x/status are not published' in line[0], result.stderr
        # every datagram re-sent, after the warm-up(s) it has (a warm-up sent before the
        # recorder had matched is lost)
        wait_until(lambda: recorded_count(out, '/v2x/raw') >= 1 + len(sent), 30,
                   'the recorder did not get every re-sent datagram', bridge, bridge_log)
        time.sleep(1.5)  # the last documents and a status after them
        assert net.stop(recorder, signal.SIGINT, timeout=20) == 0, rec_log.read_text()[-2000:]
        net.stop(bridge, signal.SIGINT)
    finally:
        net.close()

    again = bag_messages(out / 'run.mcap')
    received = [d for d in datagrams(again['/v2x/raw']) if d.data != warm]
    assert [d.data for d in received] == [d.data for d in sent]   # every byte, in order
    # --clock: the bridge's clock reads the recorded receive time as a datagram arrives,
    # unless the bridge reads it late (behind on the ones before it)
    clock_error = sorted(abs(a.receive_ns - b.receive_ns) * 1e-9
                         for a, b in zip(received, sent, strict=True))
    assert clock_error[len(clock_error) // 2] == 0.0, clock_error[-10:]

    new = spat_texts(again['/spat'])
    rec_docs, new_docs = [decode_spat(t) for t in recorded], [decode_spat(t) for t in new]
    lacking = not_in_bag(source['/v2x/status'], sent)
    assert abs(len(new_docs) - len(rec_docs)) <= COUNT_TOLERANCE + lacking, (
        len(new_docs), len(rec_docs), lacking)
    # the two bridges' clock corrections at the end, and how often each stepped (a step is a
    # revision the bridge adds)
    rec_status, new_status = last_status(source['/v2x/status']), last_status(
        again['/v2x/status'])
    shift = new_status['clock_correction_s'] - rec_status['clock_correction_s']
    revisions = new_status['clock_corrections'] - rec_status['clock_corrections']
    assert abs(shift) <= SHIFT_BOUND_S, (rec_status, new_status)
    # past the start, every document is the recorded one, its times moved by that shift and
    # its revision by those steps
    alike = common_tail(rec_docs, new_docs, revisions, shift)
    differ = len(rec_docs) - alike
    assert differ <= START_DOCUMENTS + lacking, (
        f'{shift=} {revisions=}: the recorded document {differ} from the end differs',
        rec_docs[-alike - 1], new_docs[-alike - 1])
    assert len(new_docs) - alike <= START_DOCUMENTS
    recorded_json = [json.loads(t) for t in recorded]
    identical = sum(json.loads(t) in recorded_json for t in new)
    print(f'\n{len(sent)} datagrams ({lacking} more the recorded bridge had), '
          f'{clock_error.count(0.0)} stamped at their recorded receive time (worst '
          f'{clock_error[-1] * 1e3:.1f} ms off); {len(rec_docs)} recorded documents, '
          f'{len(new_docs)} re-driven, the last {alike} alike (shift {shift * 1e3:+.3f} ms, '
          f'{revisions:+d} revisions), {identical} identical JSON')
