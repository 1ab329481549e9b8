"""Attacks on /spat (a second publisher, forged green, oversize) against a real
eco_planner_node process, over real DDS.

The planner runs as its own process in the isolated namespace; spat_attack_probe.py is the
real source, the ego vehicle and the recorder; the attacker is a third process. With a
second publisher the planner must plan a stop and say why on /planning/status.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

PROBE = str(Path(__file__).with_name('spat_attack_probe.py'))
PLANNER = ('-m', 'eco_planner_pkg.node', '--ros-args', '-p', 'planner:=optimization')
WARN = 1

# The attacker: a valid document saying "green for 60 s", either right after
# every real document (it listens to /spat) or at 50 Hz.
ATTACKER = r'''
import sys, time, rclpy
from std_msgs.msg import String
from eco_common import topics
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument, decode, encode
mode = sys.argv[1]
rclpy.init()
node = rclpy.create_node('spat_attacker')
now = lambda: node.get_clock().now().nanoseconds * 1e-9
pub = node.create_publisher(String, topics.SPAT, topics.qos_for(topics.SPAT))
def forged(revision):
    t = now()
    ev = SignalEvent('green', t - 1.0, t + 60, t + 60, t + 60)
    return String(data=encode(SpatDocument(1, revision, t, 160.0, (SignalGroup(1, (ev,)),))))
def on_spat(msg):
    doc = decode(msg.data)
    if doc.groups[0].events[0].state != 'green':  # a real one: answer it at once
        pub.publish(forged(doc.revision))
if mode == 'after_each':
    node.create_subscription(String, topics.SPAT, on_spat, topics.qos_for(topics.SPAT))
else:
    node.create_timer(0.02, lambda: pub.publish(forged(0)))
rclpy.spin(node)
'''


def _run(net, scenario: str, seconds: float, attacker: str | None = None,
         log: Path | None = None) -> dict:
    with open(log or '/dev/null', 'w') as err:
        planner = net.popen(net.python(*PLANNER), stderr=err)
    attack = net.popen(net.python('-c', ATTACKER, attacker)) if attacker else None
    try:
        done = net.run(net.python(PROBE, scenario, str(seconds)), timeout=120)
        assert done.returncode == 0, done.stderr[-3000:]
        assert planner.poll() is None, 'the planner died'
        return json.loads(done.stdout.strip().splitlines()[-1])
    finally:
        if attack is not None:
            net.stop(attack)
        net.stop(planner)


def _settled(out: dict, skip_s: float = 2.5) -> list[dict]:
    """The statuses after start-up and discovery."""
    t0 = out['status'][0]['stamp'] if out['status'] else 0.0
    return [s for s in out['status'] if s['stamp'] - t0 >= skip_s]


def _assert_stop_plan(out: dict):
    plan = out['last_plan']
    assert plan['s_max'] <= 160.0 + 1e-3 and plan['v_end'] == pytest.approx(0.0, abs=1e-3)


@pytest.mark.multiprocess
@pytest.mark.slow
@pytest.mark.parametrize('attacker', ['after_each', 'rate_50hz'])
def test_a_second_publisher_with_forged_green_gives_a_stop_plan_and_says_why(
        isolated_net, attacker):
    out = _run(isolated_net, 'real', 8.0, attacker)
    settled = _settled(out)
    assert len(settled) >= 20, out['status'][-3:]
    for s in settled:
        assert s['level'] == WARN and 'spat_untrusted' in s['status'], s
        assert 'spat_publishers: 2 publishers on /spat' in s['message'], s
    _assert_stop_plan(out)


@pytest.mark.multiprocess
@pytest.mark.slow
def test_without_an_attacker_the_same_source_is_followed(isolated_net):
    # the baseline of the attack test: the same probe alone plans to arrive at green
    out = _run(isolated_net, 'real', 5.0)
    settled = _settled(out)
    assert settled and all('spat_untrusted' not in s['status'] for s in settled)
    last = settled[-1]
    assert float(last['t_arrival']) >= out['t_green'] - 0.05, last


@pytest.mark.multiprocess
@pytest.mark.slow
def test_an_oversized_document_is_rejected_unparsed_and_named(isolated_net, tmp_path):
    # like any invalid latest document it leaves the planner without a valid signal: a
    # stop is planned until the next real document, and the log says why
    log = tmp_path / 'planner.log'
    out = _run(isolated_net, 'oversized', 5.0, log=log)
    settled = _settled(out)
    assert settled and all(s['spat_revision'] == '0' for s in settled), settled[-3:]
    # the real document and its oversized follower arrive 0.1 s apart: on a loaded host a
    # planning cycle can fall between the two and see the real one as the latest (seen once
    # in a fresh-clone make test), so most cycles, not every one, report it
    invalid = [s for s in settled if s['level'] == WARN and 'spat_invalid' in s['status']]
    assert len(invalid) >= 0.8 * len(settled), [s for s in settled if s not in invalid][:3]
    _assert_stop_plan(out)
    text = log.read_text()
    assert 'too large: at least 1027' in text and 'the limit is 65536 (spat_max_bytes)' in text


@pytest.mark.multiprocess
@pytest.mark.slow
@pytest.mark.parametrize(('scenario', 'expected'), [
    ('stamp_back', None),                       # an old document: dropped, not a fault
    ('revision_back', 'spat_revision_back'),
    ('schedule_change', 'spat_schedule_without_revision'),
])
def test_inconsistent_documents_are_rejected(isolated_net, scenario, expected):
    out = _run(isolated_net, scenario, 6.0)
    settled = _settled(out, skip_s=3.0)  # the bad documents begin by 2 s
    assert len(settled) >= 15, out['status'][-3:]
    if expected is None:
        # the forged green never replaced the real red: revision 0 throughout, arrival at
        # green, no trust fault
        for s in settled:
            assert s['spat_revision'] == '0' and 'spat_untrusted' not in s['status'], s
            assert float(s['t_arrival']) >= out['t_green'] - 0.05, s
    else:
        for s in settled:
            assert s['level'] == WARN and 'spat_untrusted' in s['status'], s
            assert expected in s['message'], s
        _assert_stop_plan(out)
