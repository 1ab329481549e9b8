import math
import subprocess
import sys
import textwrap

from builtin_interfaces.msg import Time
from eco_common.time_util import to_duration_msg, to_sec, to_time_msg
from eco_common.topics import ODOM, RELIABLE, SENSOR, SPAT, TOPICS, qos_for


def test_time_round_trip_is_exact_to_the_nanosecond():
    for seconds in (0.0, 1.5, 12.345678901, 1797269673.189406):
        msg = to_time_msg(seconds)
        # the message holds the nearest whole nanosecond, exactly
        assert msg.sec * 1_000_000_000 + msg.nanosec == round(seconds * 1e9)
        assert 0 <= msg.nanosec < 1_000_000_000
        # back to float: off by that rounding (< 0.5 ns) and the float's own resolution
        assert abs(to_sec(msg) - seconds) <= 0.5e-9 + math.ulp(seconds)
    # where a float resolves nanoseconds (below ~11 days of ROS time here) the round trip
    # message -> seconds -> message is the identity
    for ns in (0, 1, 999_999_999, 1_000_000_001, 12_345_678_901, 10**15 - 1):
        msg = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        assert to_time_msg(to_sec(msg)) == msg, ns
    assert to_sec(to_duration_msg(0.1)) == 0.1


def test_every_topic_has_a_message_type_and_deliberate_qos():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    assert qos_for(ODOM) is SENSOR
    assert qos_for(SPAT).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos_for(SPAT).reliability == ReliabilityPolicy.RELIABLE
    assert qos_for('/not/a/bench/topic') is RELIABLE
    for spec in TOPICS.values():
        pkg, kind, name = spec.type_name.split('/')
        assert kind == 'msg'
        module = __import__(f'{pkg}.msg', fromlist=[name])
        assert hasattr(module, name)


BAD_PARAM_NODE = textwrap.dedent('''
    import sys
    from rclpy.node import Node
    from eco_common.node_main import run_node
    from eco_common.params import ParamSpec, declare_all

    class N(Node):
        def __init__(self):
            super().__init__('bad_param_node')
            declare_all(self, [ParamSpec('rate_hz', 500.0, 'rate', min=1.0, max=200.0)])

    sys.exit(run_node(N))
''')


def test_run_node_turns_a_bad_parameter_into_exit_code_2_with_the_reason():
    result = subprocess.run([sys.executable, '-c', BAD_PARAM_NODE], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2
    assert 'rate_hz: 500.0 is above the maximum 200.0' in result.stderr


# A Ctrl-C that lands inside a callback, as one can land inside rclpy's own bookkeeping
# (in Future.__init__ it left a half-built Task whose __del__ printed a traceback at exit).
SELF_INTERRUPTING_NODE = textwrap.dedent('''
    import os, signal
    from eco_common.node_main import run_node
    from rclpy.node import Node

    class SelfInterrupting(Node):
        def __init__(self):
            super().__init__('self_interrupting')
            self.timer = self.create_timer(0.05, self.tick)

        def tick(self):
            self.timer.cancel()
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):   # the rest of the callback: many points to raise at
                pass
            print('callback finished', flush=True)

    print('exit', run_node(SelfInterrupting), flush=True)
''')


def test_the_first_ctrl_c_ends_the_spin_between_two_callbacks_not_inside_one():
    """run_node spins one spin_once at a time inside shutdown.uninterrupted(): the signal's
    KeyboardInterrupt waits until the executor's step is over (with rclpy.spin it was raised
    inside the callback, and 'callback finished' never came)."""
    result = subprocess.run([sys.executable, '-c', SELF_INTERRUPTING_NODE],
                            capture_output=True, text=True, timeout=60)
    assert result.stdout.splitlines() == ['callback finished', 'exit 0'], result.stderr
    assert 'Traceback' not in result.stderr
