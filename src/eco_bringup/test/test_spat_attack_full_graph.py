"""SPaT trust, end to end: a second /spat publisher with forged green during a full-graph run.

eco-run runs the default card (the real spat_sim: red for the first 34.8 s) in the
isolated namespace while an attacker on the same ROS domain answers every real document
with a valid one saying "green for 60 s" (the attack that made the vehicle cross on red
at 9.96 m/s). The planner must see two publishers, plan a stop and say why on
/planning/status; the vehicle must not cross on red. The attacker stays to the end, so the
vehicle holds at the line until the time limit (exit 5, TIMEOUT), never RED_LIGHT (6).
About a minute of real time.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from mcap_ros2.reader import read_ros2_messages

from eco_common import topics

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

DEFAULT = Path(__file__).resolve().parents[1] / 'config' / 'cards' / 'default.yaml'
ECO_RUN = [sys.executable, '-m', 'eco_bringup.run_cli']
STOP_LINE = 160.0
TIME_LIMIT_S = 45.0  # past the 34.8 s red: a vehicle not held back would cross on green

ATTACKER = r'''
import rclpy
from std_msgs.msg import String
from eco_common import topics
from eco_common.spat_codec import SignalEvent, SignalGroup, SpatDocument, decode, encode
rclpy.init()
node = rclpy.create_node('spat_attacker')
pub = node.create_publisher(String, topics.SPAT, topics.qos_for(topics.SPAT))
def forged(doc):
    t = doc.stamp
    ev = SignalEvent('green', t - 1.0, t + 60, t + 60, t + 60)
    return SpatDocument(doc.intersection_id, doc.revision, t + 0.001, doc.stop_line,
                        (SignalGroup(doc.groups[0].id, (ev,)),))
def on_spat(msg):
    doc = decode(msg.data)
    if len(doc.groups[0].events) > 1:  # a real one: answer it at once
        pub.publish(String(data=encode(forged(doc))))
node.create_subscription(String, topics.SPAT, on_spat, topics.qos_for(topics.SPAT))
rclpy.spin(node)
'''


@pytest.mark.timeout(400)
def test_forged_green_from_a_second_publisher_never_makes_the_vehicle_cross_on_red(
        isolated_net, tmp_path):
    run_dir = tmp_path / 'attacked'
    attacker = isolated_net.popen(isolated_net.python('-c', ATTACKER))
    try:
        result = isolated_net.run([*ECO_RUN, str(DEFAULT), '--run-dir', str(run_dir),
                                   '--set', f'run.limits.time_s={TIME_LIMIT_S}', '--no-eval'],
                                  timeout=380)
    finally:
        isolated_net.stop(attacker)
    out = result.stdout[-3000:] + result.stderr[-2000:]
    summary = json.loads((run_dir / 'eco-run.json').read_text())
    assert result.returncode != 6 and summary['stop_line_crossing_state'] in ('', None), out
    statuses, max_s = [], -1e9
    for m in read_ros2_messages(str(run_dir / 'run.mcap'),
                                topics=[topics.PLANNING_STATUS, topics.ODOM]):
        if m.channel.topic == topics.ODOM:
            max_s = max(max_s, m.ros_msg.pose.pose.position.x)
        else:
            statuses.append(m.ros_msg.status[0])
    assert max_s < STOP_LINE, (max_s, out)
    untrusted = [s for s in statuses if 'spat_publishers: 2 publishers on /spat' in s.message]
    # from the attacker's discovery on, every cycle with an ego state says why it plans a stop
    with_ego = [s for s in statuses if 'no ego state' not in s.message]
    assert len(untrusted) > 0.9 * len(with_ego) > 200, (statuses[-1], out)
    assert all(s.level in (1, b'\x01') for s in untrusted)  # WARN (the reader gives an int)
    # Held at the line until the time limit (5). On a starved host the tracker can miss its
    # 100 ms ECU deadline ("the process was not scheduled"): the ECU's safe stop then ends
    # the run as TRACKER_EMERGENCY (9), with the vehicle still short of the line, which the
    # assertions above have checked. Any other outcome is a failure.
    if result.returncode == 9:
        assert 'reason TIMEOUT' in summary.get('cause', '') + out, out
    else:
        assert result.returncode == 5, out
