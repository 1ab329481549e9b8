"""eco-replay: schedule, and a live replay recorded again by eval_recorder_node."""
from __future__ import annotations

import signal
import time

import pytest
from eco_bag.bag_reader import RawMessage, read_raw
from eval_recorder.replay import (
    load_replay,
    main,
    parse_subscriber_wait,
    schedule,
    subscriber_shortfall,
)
from eval_recorder.synthetic import cruise, write_synthetic_run


def test_schedule_keeps_recorded_spacing_scaled_by_rate():
    msgs = [RawMessage('/a', 'std_msgs/msg/String', t, t, b'') for t in (10**9, 2 * 10**9,
                                                                         4 * 10**9)]
    assert schedule(msgs, 1.0) == [0.0, 1.0, 3.0]
    assert schedule(msgs, 2.0) == [0.0, 0.5, 1.5]


def test_bad_arguments(tmp_path, capsys):
    assert main([str(tmp_path / 'missing')]) == 1
    assert 'no such file' in capsys.readouterr().err
    assert main([str(tmp_path), '--rate', '0']) == 2


def test_subscriber_wait_arguments_and_the_shortfall_text(tmp_path, capsys):
    assert parse_subscriber_wait(None) is None
    assert parse_subscriber_wait([]) == {}
    assert parse_subscriber_wait(['/spat', '/vehicle/odom=2']) == {'/spat': 1,
                                                                   '/vehicle/odom': 2}
    run = write_synthetic_run(tmp_path / 'src', duration=1.0, reference=cruise(8.0))
    for bad in ('spat', '/spat=two'):
        assert main([str(run), '--wait-for-subscribers', bad]) == 2
        assert 'expected /topic or /topic=N' in capsys.readouterr().err
    assert main([str(run), '--wait-timeout', '0']) == 2
    short = subscriber_shortfall({'/spat': 2, '/vehicle/odom': 1},
                                 {'/spat': 1, '/vehicle/odom': 1}, {'/spat': ['/eco_planner']})
    assert short == ['/spat matched 1 of 2 subscriber(s) (in the graph: /eco_planner)']
    assert subscriber_shortfall({'/a': 1}, {}, {}) == [
        '/a matched 0 of 1 subscriber(s) (in the graph: none)']


@pytest.mark.multiprocess
def test_replay_without_its_subscriber_names_it_and_exits_1(isolated_net, tmp_path):
    run = write_synthetic_run(tmp_path / 'src', duration=1.0, reference=cruise(8.0))
    result = isolated_net.run(isolated_net.python(
        '-m', 'eval_recorder.replay', str(run), '--wait-for-subscribers', '/spat',
        '/vehicle/odom=2', '--wait-timeout', '2'), timeout=60)
    assert result.returncode == 1, result.stderr
    line = result.stderr.strip().splitlines()[-1]
    assert 'still waiting for subscribers' in line and 'Traceback' not in result.stderr
    assert '/spat matched 0 of 1' in line and '/vehicle/odom matched 0 of 2' in line
    result = isolated_net.run(isolated_net.python(
        '-m', 'eval_recorder.replay', str(run), '--wait-for-subscribers', '/nope'), timeout=60)
    assert result.returncode == 4 and '/nope is not replayed' in result.stderr, result.stderr


RECORDED = ('/vehicle/odom', '/vehicle/accel', '/planning/trajectory', '/spat')


@pytest.mark.multiprocess
@pytest.mark.slow
def test_replay_is_recorded_back_byte_identical(isolated_net, tmp_path):
    run = write_synthetic_run(tmp_path / 'src', duration=3.0, reference=cruise(8.0),
                              odom_rate=50.0, plan_period=0.5, horizon=2.0)
    plan = load_replay(str(run), None, False)
    out = tmp_path / 'again'
    recorder = isolated_net.popen(isolated_net.python(
        '-m', 'eval_recorder.recorder_node', '--ros-args', '-p', f'output_dir:={out}',
        '-p', f'topics:=[{",".join(RECORDED)},/clock]'),
        stdout=open(tmp_path / 'rec.log', 'w'), stderr=open(tmp_path / 'rec.err', 'w'))
    while not (out / 'metadata.yaml').exists():
        time.sleep(0.05)
    started = time.monotonic()
    result = isolated_net.run(isolated_net.python(
        '-m', 'eval_recorder.replay', str(run), '--rate', '2', '--clock',
        '--wait-for-subscribers', *RECORDED), timeout=90)  # the recorder, on each
    elapsed = time.monotonic() - started
    assert result.returncode == 0, result.stderr
    # no sleep: the replay ended once the recorder had acknowledged every reliable message,
    # and the recorder's shutdown takes what DDS delivered before it finishes the bag
    assert isolated_net.stop(recorder, signal.SIGINT, timeout=20) == 0
    got: dict[str, list[bytes]] = {}
    clock_times = []
    for message in read_raw(out / 'run.mcap')[0]:
        if message.topic == '/clock':
            clock_times.append(message.log_time_ns)
        else:
            got.setdefault(message.topic, []).append(message.data)
    expected: dict[str, list[bytes]] = {}
    for m in plan.messages:
        # DDS pads a serialized payload to a multiple of 4 bytes on the wire (with zeros)
        expected.setdefault(m.topic, []).append(m.data + bytes(-len(m.data) % 4))
    for topic in ('/planning/trajectory', '/spat'):   # reliable: every message, in order
        assert got[topic] == expected[topic]
    for topic in ('/vehicle/odom', '/vehicle/accel'):  # best effort: in order, none invented
        assert len(got[topic]) >= 0.9 * len(expected[topic])
        assert all(b in expected[topic] for b in got[topic])
    assert clock_times, '/clock was not published'
    assert elapsed >= 3.0 / 2 * 0.9  # 3 s of data at rate 2
