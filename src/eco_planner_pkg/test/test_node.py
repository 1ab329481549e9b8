"""In-process node tests: real rclpy, real DDS (loopback in the test namespace)."""
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from eco_common.params import ParameterError
from eco_common.plan_msg import msg_to_trajectory
from eco_common.spat_codec import encode
from eco_common.time_util import to_time_msg
from eco_planner_pkg.node import EcoPlannerNode
from eco_planner_pkg.plugins.optimization import OptimizationPlanner
from eco_planner_pkg.scenarios import reference_spat
from eco_planner_pkg.status import msg_to_values
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from eco_common import topics


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


def planner_node(ctx, **params):
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return EcoPlannerNode(context=ctx, parameter_overrides=overrides)


class Probe:
    """Feeds the planner's inputs and records its outputs, over DDS."""

    def __init__(self, ctx):
        self.node = rclpy.create_node('planner_probe', context=ctx)
        n = self.node
        self.spat = n.create_publisher(String, topics.SPAT, topics.qos_for(topics.SPAT))
        self.odom = n.create_publisher(Odometry, topics.ODOM, topics.qos_for(topics.ODOM))
        self.accel = n.create_publisher(AccelStamped, topics.ACCEL, topics.qos_for(topics.ACCEL))
        self.plans: list[JointTrajectory] = []
        self.status: list[DiagnosticArray] = []
        n.create_subscription(JointTrajectory, topics.TRAJECTORY, self.plans.append,
                              topics.qos_for(topics.TRAJECTORY))
        n.create_subscription(DiagnosticArray, topics.PLANNING_STATUS, self.status.append,
                              topics.qos_for(topics.PLANNING_STATUS))
        # one signal plan for the probe's life: a source that moved its schedule without a
        # revision bump would be rejected by the planner's SPaT trust
        self.t0 = self.now()

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def send_ego(self, s=0.0, v=5.0, a=0.0):
        msg = Odometry()
        msg.header.stamp = to_time_msg(self.now())
        msg.header.frame_id = 'approach'
        msg.pose.pose.position.x = s
        msg.twist.twist.linear.x = v
        self.odom.publish(msg)
        acc = AccelStamped()
        acc.header.stamp = msg.header.stamp
        acc.accel.linear.x = a
        self.accel.publish(acc)

    def send_spat(self, age=0.0, text=None, t0=None):
        now = self.now()
        doc = reference_spat(t0=self.t0 if t0 is None else t0, stamp=now - age)
        self.spat.publish(String(data=text if text is not None else encode(doc)))


def spin_until(executor, cond, timeout=10.0, feed=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if feed:
            feed()
        executor.spin_once(timeout_sec=0.05)
        if cond():
            return True
    return False


def run(ctx, node, probe, cond, feed=None, timeout=10.0):
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe.node)
    try:
        return spin_until(ex, cond, timeout, feed)
    finally:
        ex.shutdown()


@pytest.mark.parametrize('name', ['stop_and_go', 'analytical', 'optimization'])
def test_plugin_is_selected_by_parameter(context, name):
    node = planner_node(context, planner=name)
    try:
        assert node.plugin.name == name and node.plugin_name == name
    finally:
        node.destroy_node()


def test_plugin_parameters_are_declared_under_its_prefix(context):
    node = planner_node(context, planner='optimization', **{'optimization.horizon_steps': 120})
    try:
        assert node.get_parameter('optimization.horizon_steps').value == 120
        assert node.plugin.problem.steps == 120   # the horizon, in steps of dt
    finally:
        node.destroy_node()


def test_plugin_parameters_are_declared_with_their_param_spec_descriptor(context):
    spec, = (p for p in OptimizationPlanner.parameters if p.name == 'horizon_steps')
    node = planner_node(context, planner='optimization')
    try:
        desc, = node.describe_parameters(['optimization.horizon_steps'])
        assert desc.description == spec.description and desc.read_only
        rng, = desc.integer_range
        assert (rng.from_value, rng.to_value) == (spec.min, spec.max)
        result, = node.set_parameters([Parameter('optimization.horizon_steps', value=200)])
        assert not result.successful   # read once by configure(): refused at runtime
    finally:
        node.destroy_node()


def test_unknown_plugin_fails_start_up_listing_the_available_ones(context):
    with pytest.raises(ParameterError) as info:
        planner_node(context, planner='warp_drive')
    msg = str(info.value)
    assert 'warp_drive' in msg
    for name in ('stop_and_go', 'analytical', 'optimization'):
        assert name in msg


def test_fresh_inputs_give_one_plan_per_cycle(context):
    # the probe's vehicle does not move; continuity would start later plans on the first
    # one (within its 1 m tolerance), so this conversion check plans from the measurement
    node = planner_node(context, planner='optimization', **{'continuity.enabled': False})
    probe = Probe(context)
    feed = lambda: (probe.send_ego(), probe.send_spat())  # noqa: E731
    assert run(context, node, probe, lambda: len(probe.plans) >= 3, feed)
    plan = msg_to_trajectory(probe.plans[-1])
    assert plan.s[0] == pytest.approx(0.0) and plan.t[0] == pytest.approx(plan.stamp)
    values = [msg_to_values(m) for m in probe.status]
    ok = [v for v in values if v['status'] == 'ok']
    assert ok, values[-3:]
    last = ok[-1]
    assert last['plugin'] == 'optimization' and last['fallback'] == 'false'
    assert last['case'] == 'cubic' and float(last['v_arrival']) == pytest.approx(10.0, abs=1e-3)
    assert set(last) >= {'plugin', 'solve_ms', 'status', 'fallback', 't_arrival', 'v_arrival',
                         'case', 'spat_revision', 'spat_age_ms'}
    node.destroy_node()
    probe.node.destroy_node()


def test_no_ego_state_gives_no_plan_and_an_error(context):
    node = planner_node(context, planner='analytical')
    probe = Probe(context)
    assert run(context, node, probe, lambda: len(probe.status) >= 3, probe.send_spat)
    assert probe.plans == []
    for m in probe.status:
        assert m.status[0].level == bytes([2])
        assert msg_to_values(m)['status'] == 'error:stale_ego'
    node.destroy_node()
    probe.node.destroy_node()


def test_stale_ego_state_stops_planning(context):
    node = planner_node(context, planner='analytical', ego_timeout=0.3)
    probe = Probe(context)
    fed = []

    def feed_ego_once():
        probe.send_spat()
        if not fed:
            probe.send_ego()
            fed.append(True)
    assert run(context, node, probe, lambda: len(probe.plans) >= 1, feed_ego_once)

    def last_is_error():
        return bool(probe.status) and \
            msg_to_values(probe.status[-1])['status'] == 'error:stale_ego'
    assert run(context, node, probe, last_is_error, probe.send_spat)
    plans_then, status_then = len(probe.plans), len(probe.status)
    run(context, node, probe, lambda: False, probe.send_spat, timeout=0.6)
    assert len(probe.status) > status_then            # still reporting every cycle ...
    assert len(probe.plans) == plans_then              # ... but no plan any more
    assert probe.status[-1].status[0].level == bytes([2])
    node.destroy_node()
    probe.node.destroy_node()


@pytest.mark.parametrize('problem', ['stale', 'invalid', 'missing'])
def test_stale_invalid_or_missing_spat_plans_a_stop_at_the_line(context, problem):
    node = planner_node(context, planner='optimization', spat_timeout=1.0)
    probe = Probe(context)
    # green now: with a fresh SPaT the plan would cross the line
    green_now = dict(t0=probe.now() - 40.0)

    def feed():
        probe.send_ego(s=100.0, v=10.0)
        if problem == 'stale':
            probe.send_spat(age=5.0, **green_now)
        elif problem == 'invalid':
            probe.send_spat(text='{"schema": "eco_spat/1", "revision": "x"}')
    assert run(context, node, probe, lambda: len(probe.plans) >= 2, feed)
    plan = msg_to_trajectory(probe.plans[-1])
    assert plan.s.max() <= 160.0 + 1e-3
    assert plan.v[-1] == pytest.approx(0.0, abs=1e-3)
    values = msg_to_values(probe.status[-1])
    expected = {'stale': 'spat_stale', 'invalid': 'spat_invalid', 'missing': 'no_spat'}[problem]
    assert expected in values['status']
    assert probe.status[-1].status[0].level == bytes([1])
    if problem == 'invalid':
        assert node.spat_rejected >= 1
    node.destroy_node()
    probe.node.destroy_node()


def test_fresh_spat_overrides_an_old_one(context):
    node = planner_node(context, planner='analytical')
    probe = Probe(context)
    t0 = probe.now()

    def feed():
        probe.send_ego(s=100.0, v=10.0)
        probe.send_spat(t0=t0)
    assert run(context, node, probe, lambda: len(probe.plans) >= 2, feed)
    before = msg_to_values(probe.status[-1])
    # a red extension arrives as a new revision
    def feed_ext():
        probe.send_ego(s=100.0, v=10.0)
        doc = reference_spat(t0=t0, red_extension=6.0, revision=1, stamp=probe.now())
        probe.spat.publish(String(data=encode(doc)))
    assert run(context, node, probe,
               lambda: msg_to_values(probe.status[-1])['spat_revision'] == '1', feed_ext)
    after = msg_to_values(probe.status[-1])
    assert float(after['t_arrival']) == pytest.approx(float(before['t_arrival']) + 6.0, abs=0.2)
    node.destroy_node()
    probe.node.destroy_node()


def test_continuity_starts_the_next_plan_on_the_previous_one(context):
    node = planner_node(context, planner='optimization')
    probe = Probe(context)
    feed = lambda: (probe.send_ego(), probe.send_spat())  # noqa: E731
    assert run(context, node, probe, lambda: len(probe.plans) >= 3, feed)
    previous, later = msg_to_trajectory(probe.plans[-2]), msg_to_trajectory(probe.plans[-1])
    # the measured s stays 0 while the plan moves on: each plan starts on the one before.
    # Absolute ROS times (~1.8e9 s) are resolved to 2.4e-7 s in float64, and the message
    # carries whole nanoseconds: at ~5 m/s that is up to ~2 µm, far below the 1 m
    # continuity tolerance the test is about.
    assert later.s[0] == pytest.approx(previous.sample(later.stamp).s, abs=1e-5)
    assert later.s[0] > 0.0
    node.destroy_node()
    probe.node.destroy_node()


SLOW = '''
import time
from eco_planner_pkg.plugins.stop_and_go import StopAndGoPlanner

class Slow(StopAndGoPlanner):
    name = "slow"

    def plan(self, ego, signal, now):
        time.sleep(2.0)  # a 2 s call: the node's deadline must hold anyway
        return super().plan(ego, signal, now)
'''


def test_a_slow_plugin_is_not_waited_for_the_bench_plans_meanwhile(context, tmp_path,
                                                                    monkeypatch):
    from eco_planner_pkg.status import fallback_cause
    from eco_planner_pkg.testing import write_plugin_distribution
    write_plugin_distribution(tmp_path, 'eco_slow_planner', SLOW,
                              {'slow': 'eco_slow_planner:Slow'})
    monkeypatch.syspath_prepend(str(tmp_path))
    node = planner_node(context, planner='slow')
    probe = Probe(context)
    feed = lambda: (probe.send_ego(), probe.send_spat())  # noqa: E731
    started = time.monotonic()
    # a plan every cycle (0.1 s), not one per 2 s: the bench's fallback, its cause named
    assert run(context, node, probe, lambda: len(probe.plans) >= 8, feed, timeout=20.0)
    took = time.monotonic() - started
    node.close()
    values = [msg_to_values(m) for m in probe.status]
    assert all(v['fallback'] == 'true' and fallback_cause(v['status']) == 'deadline'
               for v in values), [v['status'] for v in values]
    assert any('busy' in v['status'] for v in values)
    assert took < 5.0, took  # eight plans in well under the four calls they would take
    assert len(msg_to_trajectory(probe.plans[-1])) > 2  # the bench's plan, a whole one
    node.destroy_node()
    probe.node.destroy_node()


def _external_plan(probe, s0: float, v: float = 10.0, n: int = 100) -> JointTrajectory:
    from eco_common.plan_msg import trajectory_to_msg
    from eco_common.trajectory import Trajectory
    now = probe.now()
    t = now + 0.1 * np.arange(n)
    return trajectory_to_msg(Trajectory.from_arrays(t, s0 + v * (t - now), np.full(n, v),
                                                    np.zeros(n), now))


def test_an_external_planners_plans_pass_the_contract_and_a_second_publisher_is_refused(
        context):
    """planner external: the plans another process publishes are the node's plugin output,
    checked as any; with a second publisher on the topic none is used (the bench's plan,
    with the reason)."""
    node = planner_node(context, planner='external')
    probe = Probe(context)
    theirs = probe.node.create_publisher(JointTrajectory, topics.EXTERNAL_TRAJECTORY,
                                         topics.qos_for(topics.EXTERNAL_TRAJECTORY))

    def feed():
        probe.send_spat(t0=probe.t0 - 40.0)  # green for the next 50 s
        probe.send_ego(s=100.0, v=10.0)
        theirs.publish(_external_plan(probe, 100.0))

    def statuses():
        return [msg_to_values(m) for m in probe.status]
    try:
        assert run(context, node, probe, lambda: any(
            v['status'] == 'ok' and v['plugin'] == 'external' for v in statuses()), feed)
        intruder_node = rclpy.create_node('intruder', context=context)
        intruder = intruder_node.create_publisher(JointTrajectory, topics.EXTERNAL_TRAJECTORY,
                                                  topics.qos_for(topics.EXTERNAL_TRAJECTORY))
        probe.status.clear()

        def feed_both():
            feed()
            intruder.publish(_external_plan(probe, 100.0, v=10.5))
        assert run(context, node, probe, lambda: any(
            '2 publishers on /planning/external/trajectory' in m.status[0].message
            and msg_to_values(m)['status'] == 'fallback:planner_exception'
            for m in probe.status), feed_both)
        intruder_node.destroy_node()
    finally:
        node.close()
        node.destroy_node()
        probe.node.destroy_node()
