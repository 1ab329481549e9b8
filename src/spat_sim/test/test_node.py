"""spat_sim_node in-process with real DDS: rate, validity, the extension after the trigger,
start-up refusal of bad parameters, runtime stale switch, plan files. Run via netns-run."""
from __future__ import annotations

import pytest
import rclpy
import yaml
from eco_common.params import ParameterError
from eco_common.testing import spin_for
from eco_common.time_util import to_time_msg
from eco_common.topics import APPROACH_FRAME, ODOM, SPAT, qos_for
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from spat_sim.node import SpatSimNode, main
from std_msgs.msg import String

from eco_common import spat_codec as codec


class Probe:
    """Test-side node: records /spat and publishes a constant-speed drive on /vehicle/odom."""

    def __init__(self, context, add):
        self.node = add(rclpy.create_node('spat_probe', context=context))
        self.received: list[tuple[float, codec.SpatDocument]] = []
        self.bad: list[str] = []
        self.node.create_subscription(String, SPAT, self._on_spat, qos_for(SPAT))
        self.odom = self.node.create_publisher(Odometry, ODOM, qos_for(ODOM))

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _on_spat(self, msg):
        try:
            self.received.append((self.now(), codec.decode(msg.data)))
        except codec.SpatError as err:
            self.bad.append(str(err))

    def publish_odom(self, t, s, v):
        msg = Odometry()
        msg.header.stamp = to_time_msg(t)
        msg.header.frame_id = APPROACH_FRAME
        msg.pose.pose.position.x = s
        msg.twist.twist.linear.x = v
        self.odom.publish(msg)




def test_documents_at_rate_and_extension_after_trigger(ros):
    context, executor, add = ros
    probe = Probe(context, add)
    # A short approach so the trigger comes within a second: the stop line at 160 m and a
    # trigger 150 m before it put the trigger point at s = 10 m, passed 1.2 s after start.
    node = add(SpatSimNode(context=context, parameter_overrides=[
        Parameter('red_extension_s', value=4.0),
        Parameter('trigger_distance_m', value=150.0)]))
    speed, s_start = 10.0, -2.0
    t_start = probe.now()

    def tick_odom():
        t = probe.now()
        probe.publish_odom(t, s_start + speed * (t - t_start), speed)

    spin_for(executor, 3.0, every=tick_odom)
    assert not probe.bad
    docs = [d for _, d in probe.received]
    assert len(docs) >= 15, len(docs)
    # Rate over the steady part (by generation stamp; latency is 0 here).
    stamps = [d.stamp for d in docs if d.stamp > t_start + 0.5]
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert rate == pytest.approx(10.0, rel=0.2), rate
    # t0 = 0.2 s after start; trigger at s = 10 m, 1.2 s after start.
    t0 = t_start + 0.2
    trigger = t_start + 1.2
    fired = node.generator.actuator.fired
    assert len(fired) == 1 and fired[0].trigger_time == pytest.approx(trigger, abs=0.05)
    before = [d for d in docs if t0 + 0.1 < d.stamp < fired[0].trigger_time]
    after = [d for d in docs if d.stamp >= fired[0].trigger_time]
    assert before and after
    red_before = before[-1].group().event_at(before[-1].stamp)
    red_after = after[0].group().event_at(after[0].stamp)
    assert red_before.state == red_after.state == 'red'
    assert red_before.max_end == pytest.approx(red_before.likely_end + 6.0)
    assert red_after.likely_end == pytest.approx(red_before.likely_end + 4.0, abs=1e-6)
    assert red_after.max_end == red_after.likely_end
    assert red_before.likely_end == pytest.approx(t0 + 34.8, abs=0.05)
    assert {d.revision for d in after} == {before[-1].revision + 1}
    assert len({d.revision for d in before}) == 1


def test_runtime_stale_switch_stops_publishing(ros):
    context, executor, add = ros
    probe = Probe(context, add)
    node = add(SpatSimNode(context=context))
    spin_for(executor, 0.8)
    assert len(probe.received) >= 4
    result = node.set_parameters([Parameter('stale', value=True)])[0]
    assert result.successful
    spin_for(executor, 0.3)  # let in-flight messages land
    count = len(probe.received)
    spin_for(executor, 0.8)
    assert len(probe.received) == count
    refused = node.set_parameters([Parameter('loss_probability', value=1.5)])[0]
    assert not refused.successful and 'loss_probability' in refused.reason


def test_loss_in_the_node_drops_publications(ros):
    context, executor, add = ros
    probe = Probe(context, add)
    node = add(SpatSimNode(context=context, parameter_overrides=[
        Parameter('loss_probability', value=0.5), Parameter('seed', value=3),
        Parameter('publish_period_s', value=0.02)]))
    spin_for(executor, 2.0)
    stats = node.channel.stats
    assert stats.offered >= 40
    assert 0.25 < stats.lost / stats.offered < 0.75
    assert node.published == stats.offered - stats.lost
    spin_for(executor, 0.2)
    assert len(probe.received) >= node.published - 2  # reliable QoS: all delivered ones land


def test_latency_delays_delivery_and_keeps_the_generation_stamp(ros):
    context, executor, add = ros
    probe = Probe(context, add)
    add(SpatSimNode(context=context, parameter_overrides=[
        Parameter('latency_s', value=0.3), Parameter('latency_jitter_s', value=0.05)]))
    spin_for(executor, 2.0)
    ages = sorted(received - doc.stamp for received, doc in probe.received)
    assert len(ages) >= 10
    median = ages[len(ages) // 2]
    assert ages[0] >= 0.3 - 0.005              # never early
    assert 0.3 < median < 0.3 + 0.05 + 0.1     # jitter bound plus scheduling slack on 2 cores
    stamps = [doc.stamp for _, doc in probe.received]
    rate = (len(stamps) - 1) / (max(stamps) - min(stamps))
    assert rate == pytest.approx(10.0, rel=0.2)


def test_plan_file_is_used(ros, tmp_path):
    context, executor, add = ros
    plan = tmp_path / 'plan.yaml'
    plan.write_text(yaml.safe_dump({'schema': 'eco_signal_plan/1', 'intersection_id': 42,
                                    'stop_line': 90.0, 'red_s': 20.0, 'yellow_s': 4.0,
                                    'green_s': 26.0}))
    probe = Probe(context, add)
    add(SpatSimNode(context=context, parameter_overrides=[
        Parameter('plan_file', value=str(plan)), Parameter('anchor', value='absolute'),
        Parameter('cycle_start', value=0.0)]))
    spin_for(executor, 0.5)
    doc = probe.received[-1][1]
    assert doc.intersection_id == 42 and doc.stop_line == 90.0
    ev = doc.group().events[0]
    assert round(ev.likely_end - ev.start, 6) in (20.0, 26.0, 4.0)


@pytest.mark.parametrize('overrides, needle', [
    ([Parameter('red_extension_s', value=8.0)], 'red_extension_s'),
    ([Parameter('loss_probability', value=1.5)], 'loss_probability'),
    ([Parameter('red_s', value=30)], 'red_s'),
    ([Parameter('anchor', value='sometime')], 'anchor'),
    ([Parameter('trigger_mode', value='maybe')], 'trigger_mode'),
    ([Parameter('plan_file', value='/nonexistent/plan.yaml')], 'cannot read'),
])
def test_invalid_parameters_fail_start_up_with_a_reason(ros, overrides, needle):
    context, _, _ = ros
    with pytest.raises(ParameterError) as info:
        SpatSimNode(context=context, parameter_overrides=overrides)
    assert needle in str(info.value)


def test_main_exits_2_on_a_bad_parameter(capsys):
    code = main(['--ros-args', '-p', 'red_extension_s:=7.0'])
    assert code == 2
    assert 'red_extension_s' in capsys.readouterr().err
