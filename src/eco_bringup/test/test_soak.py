"""The soak figures from a run directory written the way eco-run writes one: a candump
can.log, a rosbag2 MCAP of the status topics (real CDR, through eco_bag's
BagWriter), the node parameter files and eco-run.json."""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from dbw_can_bridge.protocol import THROTTLE_CMD, VEHICLE_STATE
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eco_bag.mcap_bag import BagWriter, TopicInfo
from eco_bringup.soak import SoakFigures, analyse, can_frames, render
from eco_common.time_util import to_time_msg
from rclpy.serialization import serialize_message

from eco_common import topics

BASE = 1000.0
STEPS = 100  # tracker steps at 50 Hz: 2 s


def test_can_frames_are_read_by_id_in_time_order(tmp_path):
    log = tmp_path / 'can.log'
    log.write_text('(100.020000) vcan0 1B2#0000000000000000\n'
                   '(100.010000) vcan0 1B2#0000000000000000\n'
                   '(100.021000) vcan0 1A0#0000000000000000\n')
    frames = can_frames(log)
    assert np.allclose(frames[VEHICLE_STATE], [100.01, 100.02])
    assert np.allclose(frames[THROTTLE_CMD], [100.021])


def test_render_names_each_target_and_verdict():
    fig = SoakFigures(duration_s=600, commands=30000, state_age_p50_ms=3.0,
                      state_age_p99_ms=12.0, transport_p50_ms=0.6, transport_p99_ms=2.5,
                      jitter_p99_ms=4.0, ecu_timeouts=0, cpu_percent={'tracker': 20.0})
    text = render(fig)
    assert fig.verdicts() == {'ecu_timeouts': True, 'state_age_p99_ms': True,
                              'transport_p99_ms': False, 'jitter_p99_ms': True}
    assert '| 12.00 ms | ≤ 15 ms' in text and '| tracker | 20.0 |' in text


def _status(stamp: float, name: str, values: dict) -> bytes:
    msg = DiagnosticArray()
    msg.header.stamp = to_time_msg(stamp)
    msg.status = [DiagnosticStatus(name=name, values=[
        KeyValue(key=k, value=str(v)) for k, v in values.items()])]
    return serialize_message(msg)


def _params(run_dir, node: str, values: dict):
    (run_dir / 'params').mkdir(exist_ok=True)
    (run_dir / 'params' / f'{node}.yaml').write_text(
        yaml.safe_dump({'/**': {'ros__parameters': values}}))


@pytest.fixture
def soak_run(tmp_path):
    """Tracker steps alternate: even k on a fresh VEHICLE_STATE (trigger 'state', step
    0.5 ms after the frame, command 1.5 ms after it), odd k on the timer (the step 11 ms
    after the frame it uses, command 12 ms after it, when a newer frame is 2 ms old)."""
    run_dir = tmp_path / 'run'
    run_dir.mkdir()
    lines = []
    for m in range(2 * STEPS + 2):  # VEHICLE_STATE every 10 ms
        lines.append((BASE + 0.01 * m, f'{VEHICLE_STATE:03X}'))
    events = []
    for k in range(2):  # before the engagement: not counted
        events.append((BASE - 0.5 + 0.02 * k, topics.CONTROL_STATUS, 'tracker',
                       {'mode': 'ENGAGING', 'odom_stamp': BASE, 'trigger': 'state',
                        'state_age_ms': 99.0}))
    for k in range(STEPS):
        frame = BASE + 0.02 * k
        state = k % 2 == 0
        step = frame + (0.0005 if state else 0.011)
        lines.append((step + 0.001, f'{THROTTLE_CMD:03X}'))
        events.append((step, topics.CONTROL_STATUS, 'tracker',
                       {'mode': 'TRACKING', 'odom_stamp': f'{frame:.6f}',
                        'trigger': 'state' if state else 'timer',
                        'state_age_ms': 0.5 if state else 11.0}))
    for k in range(20):
        events.append((BASE + 0.1 * k, topics.PLANNING_STATUS, 'planner',
                       {'solve_ms': 150.0 if k == 7 else 5.0,
                        'fallback': 'true' if k == 3 else 'false'}))
    events.append((BASE, topics.DBW_STATUS, 'dbw', {'timeouts': 3, 'report_timeouts': 0}))
    events.append((BASE + 1.9, topics.DBW_STATUS, 'dbw', {'timeouts': 5, 'report_timeouts': 1}))
    (run_dir / 'can.log').write_text(''.join(
        f'({t:.6f}) vcan0 {cid}#0000000000000000\n' for t, cid in sorted(lines)))
    bag = BagWriter(run_dir)
    for topic in (topics.CONTROL_STATUS, topics.PLANNING_STATUS, topics.DBW_STATUS):
        bag.add_topic(TopicInfo(topic, 'diagnostic_msgs/msg/DiagnosticArray', ()))
    for stamp, topic, name, values in sorted(events, key=lambda e: e[0]):
        ns = int(round(stamp * 1e9))
        bag.write(topic, _status(stamp, name, values), ns, ns)
    bag.close()
    _params(run_dir, 'tracker', {'control_rate_hz': 50.0})
    _params(run_dir, 'planner', {'replan_period': 0.1})
    (run_dir / 'eco-run.json').write_text(json.dumps({
        'timings_s': {'ready_s': 2.0, 'test_s': 6.0, 'stop_s': 2.0},
        'cpu_s': {'tracker': 2.5, 'planner': 1.0}}))
    return run_dir


def test_analyse_reads_the_figures_of_a_recorded_run(soak_run):
    assert (soak_run / 'run.mcap').is_file()
    fig = analyse(soak_run)
    approx = lambda x: pytest.approx(x, abs=1e-3)  # noqa: E731  (ms; the log has µs)
    assert fig.control_period_ms == approx(20.0)
    assert fig.commands == STEPS  # the ENGAGING statuses are not counted
    # half the commands 1.5 ms after their state, half 12 ms: p50 midway, p99 the larger
    assert fig.state_age_p50_ms == approx(6.75) and fig.state_age_p99_ms == approx(12.0)
    # the freshest frame on the bus at each command: 1.5 ms or 2 ms old
    assert fig.freshest_state_age_p50_ms == approx(1.75)
    assert fig.freshest_state_age_p99_ms == approx(2.0)
    assert fig.tracker_state_age_p99_ms == approx(11.0)
    # transport share only for the steps the state triggered
    assert fig.transport_p50_ms == approx(0.5) and fig.transport_p99_ms == approx(0.5)
    # steps 30.5 and 9.5 ms apart: 10.5 ms off the 20 ms period each
    assert fig.jitter_p99_ms == approx(10.5)
    assert fig.duration_s == pytest.approx(0.02 * (STEPS - 1) + 0.0105, abs=1e-6)
    assert fig.planner_cycles == 20 and fig.planner_fallbacks == 1
    assert fig.planner_deadline_misses == 1  # 150 ms > δ = 100 ms
    assert fig.planner_solve_p99_ms == pytest.approx(5.0 + 0.81 * 145.0)
    assert fig.ecu_timeouts == 2 and fig.bridge_report_timeouts == 1
    assert fig.cpu_percent == {'tracker': 25.0, 'planner': 10.0}
    assert fig.notes == []
    assert fig.verdicts() == {'ecu_timeouts': False, 'state_age_p99_ms': True,
                              'transport_p99_ms': True, 'jitter_p99_ms': False}


def test_analyse_without_matching_state_frames_says_so(soak_run):
    (soak_run / 'can.log').write_text('(1.000000) vcan0 1A0#0000000000000000\n')
    fig = analyse(soak_run)
    assert fig.commands == 0 and np.isnan(fig.state_age_p99_ms)
    assert fig.notes and 'odom_stamp' in fig.notes[0]
