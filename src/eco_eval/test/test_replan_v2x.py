"""eco-replan --redecode against real recorded V2X chains.

The bags come from real runs: one of the v2x-spatem card (eco-run in a private network
namespace, time limit cut short: the outcome does not matter, only the chain's recording:
spat_sim's RSU -> SPATEM over UDP -> v2x_bridge_node -> /spat, and /v2x/raw beside it), and
one of the chain alone (the recorder, v2x_bridge_node and spat_sim_node with that run's
parameters) started so the bag holds every datagram the bridge got.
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
from eco_bag.bag_reader import decode, read_raw
from eco_common.testing import one_line
from eco_isolation import IsolatedNetwork, record_card_run
from eval_recorder.synthetic import cruise, write_synthetic_run

from eco_eval import replan as R
from eco_eval import replan_cli
from eval_recorder import replay

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

CARD = Path(__file__).resolve().parents[2] / 'eco_bringup' / 'config' / 'cards' / \
    'v2x-spatem.yaml'


@pytest.fixture(scope='module')
def v2x_run(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp('v2x') / 'run'
    result = record_card_run(CARD, run_dir, 'run.limits.time_s=10',
                             'planner.plugin=analytical')
    # any outcome: a time limit this short ends the drive before the stop line
    assert (run_dir / 'run.mcap').is_file(), result.stdout[-3000:] + result.stderr[-2000:]
    return run_dir


def _wait(check, timeout: float, what: str, proc, log: Path):
    deadline = time.monotonic() + timeout
    while not check():
        assert proc.poll() is None, f'{what}: exited {proc.returncode}: ' + \
            log.read_text()[-2000:]
        assert time.monotonic() < deadline, f'{what}: ' + log.read_text()[-2000:]
        time.sleep(0.1)


def _count(bag_dir: Path, topic: str) -> int:
    """What the recorder's metadata.yaml (rewritten about once a second) counts on topic."""
    try:
        info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())
        topics = info['rosbag2_bagfile_information'].get('topics_with_message_count') or []
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return 0
    return sum(t['message_count'] for t in topics if t['topic_metadata']['name'] == topic)


def record_whole_chain(v2x_run: Path, out: Path, tmp: Path,
                       seconds: float = 6.0) -> tuple[Path, int]:
    """The V2X chain with the parameters of `v2x_run`, recorded from its first datagram:
    the bridge is up and the recorder has matched its /v2x/raw (it has recorded a warm-up
    datagram the bridge refuses: the recorded first one with a trailing byte, sent again
    until it is recorded) before the RSU (spat_sim_node) sends anything, so the bag lacks
    none of the bridge's datagrams but warm-ups. The bag, and the warm-ups sent."""
    bridge_params = yaml.safe_load((v2x_run / 'params' / 'all.yaml').read_text())['v2x_bridge']
    all_params = tmp / 'all.yaml'   # what the recorder stores, as eco-run's
    all_params.write_text(yaml.safe_dump({'v2x_bridge': bridge_params}))
    first = next(m for m in read_raw(v2x_run / 'run.mcap', topics=('/v2x/raw',))[0])
    warm = bytes(decode(first).data) + b'\x00'
    port = int(bridge_params['port'])
    net = IsolatedNetwork()
    warmups = 0
    logs = {name: tmp / f'{name}.log' for name in ('recorder', 'bridge', 'spat')}
    try:
        def start(name, *argv):
            return net.popen([sys.executable, '-m', *argv], stdout=open(logs[name], 'w'),
                             stderr=subprocess.STDOUT)
        recorder = start('recorder', 'eval_recorder.recorder_node', '--ros-args',
                         '-p', f'output_dir:={out}', '-p', 'topics:=[/spat,/v2x/raw,/v2x/status]',
                         '-p', f'parameters_file:={all_params}')
        _wait(lambda: (out / 'metadata.yaml').exists(), 30, 'recorder', recorder,
              logs['recorder'])
        bridge = start('bridge', 'v2x_bridge.node', '--ros-args', '--params-file',
                       str(v2x_run / 'params' / 'v2x.yaml'))
        _wait(lambda: f':{port} -> /spat' in logs['bridge'].read_text(), 30, 'bridge', bridge,
              logs['bridge'])

        def warmed() -> bool:
            nonlocal warmups
            if _count(out, '/v2x/raw') >= 1:
                return True
            warmups += 1
            net.run([sys.executable, '-c', 'import socket, sys; socket.socket(socket.AF_INET, '
                     'socket.SOCK_DGRAM).sendto(bytes.fromhex(sys.argv[1]), ("127.0.0.1", '
                     f'{port}))', warm.hex()], timeout=30).check_returncode()
            time.sleep(0.9)
            return False
        _wait(warmed, 60, 'the recorder never got the warm-up datagram', bridge, logs['bridge'])
        spat = start('spat', 'spat_sim.node', '--ros-args', '--params-file',
                     str(v2x_run / 'params' / 'spat.yaml'))
        _wait(lambda: _count(out, '/spat') >= seconds * 10, 60, 'the chain', spat, logs['spat'])
        assert net.stop(spat, signal.SIGINT, timeout=10) == 0, logs['spat'].read_text()[-2000:]
        time.sleep(0.5)
        net.stop(bridge, signal.SIGINT, timeout=10)
        time.sleep(0.5)
        assert net.stop(recorder, signal.SIGINT, timeout=20) == 0, \
            logs['recorder'].read_text()[-2000:]
    finally:
        net.close()
    return out, warmups


def recorded(run: Path):
    messages, metadata, _ = read_raw(run / 'run.mcap', topics=('/v2x/raw', '/spat',
                                                               '/v2x/status'))
    raw = [m for m in messages if m.topic == '/v2x/raw']
    spat = [m for m in messages if m.topic == '/spat']
    status = [(m.log_time_ns, json.loads(decode(m).data)) for m in messages
              if m.topic == '/v2x/status']
    return raw, spat, status, metadata


def texts(spat) -> list[str]:
    return [decode(m).data for m in spat]


def test_every_re_decoded_document_is_the_recorded_one(v2x_run, tmp_path):
    """The receiver is deterministic given the same datagrams and receive times: decoded
    again from a bag that holds every datagram the bridge got, with the recorded bridge
    parameters, at the recorded receive times, every document is the recorded one, the
    same JSON text, in the recorded order, and the rejections are the bridge's."""
    run, warmups = record_whole_chain(v2x_run, tmp_path / 'chain', tmp_path)
    raw, spat_messages, status, metadata = recorded(run)
    spat = texts(spat_messages)
    assert len(raw) >= 50 and len(spat) >= 50, (len(raw), len(spat))
    values = R.recorded_bridge_parameters(metadata)
    assert values['intersection_id'] == 1 and values['clock_mode'] == 'measured'
    got = R.redecode(raw, spat, values, status)
    # the bag holds every datagram but the warm-ups sent before the recorder had matched
    recorded_warmups = got.rejected.get('trailing_bytes', 0)
    assert 1 <= recorded_warmups and got.not_in_bag == warmups - recorded_warmups, \
        (warmups, got.summary())
    assert got.datagrams == len(raw)
    assert [text for _, text in got.documents] == spat
    assert got.equal == got.recorded == len(spat) and got.only_redecoded == 0
    # each at its datagram's receive time; the recorder got the bridge's a little later
    assert all(at <= m.log_time_ns for (at, _), m in zip(got.documents, spat_messages,
                                                          strict=True))
    # the same rejections, by reason, as the bridge's last status counted them (less those
    # of the datagrams after it), the warm-ups apart
    before = R.redecode([m for m in raw if m.log_time_ns <= status[-1][0]], [], values)
    bridge = dict(got.bridge_rejected)
    assert bridge.pop('trailing_bytes') == warmups
    assert {k: v for k, v in before.rejected.items() if k != 'trailing_bytes'} == bridge
    print('\n' + '\n'.join(got.summary_lines()))


def test_an_eco_run_recording_lacks_the_first_datagrams(v2x_run):
    """The same on eco-run's bag, where the recorder subscribes to /v2x/raw once it has
    discovered it (every 0.5 s) and the bridge has datagrams from its start: the bag lacks
    those /v2x/raw (volatile) but holds the /spat they made (latched). Decoded without
    them, the receiver starts from another state, so the first documents may differ; the
    report says how many datagrams the bridge had that the bag lacks. Deterministic all
    the same: twice decoded, the same documents; and once the bag holds every datagram
    the bridge counted, every recorded document is re-decoded, and those the bag lacks are
    the first ones, published before the recorder matched /spat (a suite run on
    2026-12-25 had 17 of 153 so: the test had required every one)."""
    raw, spat_messages, status, metadata = recorded(v2x_run)
    spat = texts(spat_messages)
    values = R.recorded_bridge_parameters(metadata)
    got = R.redecode(raw, spat, values, status)
    assert got.datagrams == len(raw) >= 50 and got.not_in_bag is not None
    assert [t for _, t in R.redecode(raw, spat, values, status).documents] == \
        [t for _, t in got.documents]
    if got.not_in_bag == 0:
        # every recorded document is re-decoded; the bag may lack the first /spat when the
        # recorder matched /spat after /v2x/raw (latched: it got only the last of them)
        assert got.equal == got.recorded == len(spat), got.summary()
        assert got.equal + got.before_spat_recorded == len(got.documents), got.summary()
        if got.before_spat_recorded:
            assert 'before the recorder had matched /spat' in got.summary_lines()[1]
        # the same bag with its first five /spat more missing says five more
        later = R.redecode(raw, spat[5:], values, status)
        assert later.before_spat_recorded == got.before_spat_recorded + 5
    else:
        assert 'the bag lacks' in got.summary_lines()[1]
    print('\n' + '\n'.join(got.summary_lines()))


def _one_line(capsys) -> str:
    return one_line(capsys.readouterr().err)


def test_a_run_without_datagrams_or_bridge_parameters_exits_2(tmp_path, capsys):
    plain = write_synthetic_run(tmp_path / 'plain', duration=2.0, reference=cruise(8.0),
                                odom_rate=20.0, plan_period=0.5, horizon=2.0)
    assert replan_cli.main([str(plain), '--redecode']) == replay.Exit.USAGE == 2
    line = _one_line(capsys)
    assert '--redecode' in line and 'no /v2x/raw datagrams' in line
    assert R.recorded_bridge_parameters({}) is None
    assert R.recorded_bridge_parameters({'eco_parameters': {'yaml': 'eco_planner:\n'
                                                            '  planner: analytical\n'}}) is None
    with pytest.raises(R.BridgeParameterError, match='clock_mode'):
        R.redecode([], [], {'intersection_id': 1, 'stop_line': 10.0, 'clock_mode': 'maybe'})


def test_eco_replan_redecode_gives_the_planner_the_re_decoded_spat(v2x_run, tmp_path):
    """The whole CLI in the isolated namespace: the planner gets the re-decoded documents
    (the new run records its inputs: its /spat is them, byte for byte in JSON), and the
    report says how many equal the recorded ones."""
    raw, spat, status, metadata = recorded(v2x_run)
    expected = R.redecode(raw, texts(spat), R.recorded_bridge_parameters(metadata), status)
    out = tmp_path / 'replan'
    net = IsolatedNetwork()
    try:
        result = net.run([sys.executable, '-m', 'eco_eval.replan_cli', str(v2x_run),
                          '--redecode', '--record-inputs', '--planner', 'analytical',
                          '--rate', '2', '--run-dir', str(out)], timeout=240)
    finally:
        net.close()
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    assert 'Traceback' not in result.stderr
    info = json.loads((out / 'replan.json').read_text())
    assert info['redecode'] == json.loads(json.dumps(expected.summary()))
    line = expected.summary_lines()[0]
    assert line in result.stdout and line in result.stderr
    assert 'SPaT re-decoded from /v2x/raw (--redecode)' in (out / 'replan.md').read_text()
    replayed = [json.loads(decode(m).data)
                for m in read_raw(out / 'run.mcap', topics=('/spat',))[0]]
    # reliable and latched: every document the planner was sent, in order
    assert replayed == [json.loads(t) for _, t in expected.documents]
