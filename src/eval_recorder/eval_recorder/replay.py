"""eco-replay RUN [--rate r] [--topics ...] [--clock]: republish a recorded run.

Messages are published as recorded (raw CDR, no re-encoding) with the recorded QoS offer
and the recorded timing: message k goes out at start + (log_time_k − log_time_0) / rate.
With --clock, /clock carries the recorded log time (at every message and at 100 Hz of
wall time between them), so nodes started with use_sim_time see the run's own time,
e.g. a planner re-run open-loop against the recorded SPaT and state.
"""
from __future__ import annotations

import argparse
import sys
import threading
import time
from dataclasses import dataclass

from eco_common.node_main import run_node
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from eco_common import topics as T
from eval_recorder import qos_yaml
from eval_recorder.bag_reader import RawMessage, RunLoadError, read_raw, resolve_files
from eval_recorder.msg_definitions import message_class


@dataclass(frozen=True)
class ReplayPlan:
    messages: list[RawMessage]
    qos: dict[str, QoSProfile]
    types: dict[str, str]


def schedule(messages: list[RawMessage], rate: float) -> list[float]:
    """Wall-clock offsets (s) from the start at which each message is published."""
    if not messages:
        return []
    first = messages[0].log_time_ns
    return [(m.log_time_ns - first) * 1e-9 / rate for m in messages]


def load_replay(path: str, topics: list[str] | None, allow_truncated: bool,
                exclude: frozenset[str] = frozenset()) -> ReplayPlan:
    from mcap.reader import make_reader

    messages: list[RawMessage] = []
    qos: dict[str, QoSProfile] = {}
    types: dict[str, str] = {}
    for f in resolve_files(path):
        msgs, _meta, _torn = read_raw(f, allow_truncated)
        messages.extend(m for m in msgs if not topics or m.topic in topics)
        with open(f, 'rb') as handle:
            try:
                summary = make_reader(handle).get_summary()
            except Exception:  # noqa: BLE001 - a torn file has no summary; defaults below
                summary = None
            channels = summary.channels.values() if summary else []
            for ch in channels:
                offers = qos_yaml.load_profiles(ch.metadata.get('offered_qos_profiles', ''))
                if offers and ch.topic not in qos:
                    qos[ch.topic] = qos_yaml.dict_to_profile(offers[0])
    if exclude:
        messages = [m for m in messages if m.topic not in exclude]
    for m in messages:
        types.setdefault(m.topic, m.type_name)
        qos.setdefault(m.topic, T.qos_for(m.topic))
    messages.sort(key=lambda m: m.log_time_ns)
    return ReplayPlan(messages, qos, types)


class ReplayNode(Node):
    def __init__(self, plan: ReplayPlan, rate: float, publish_clock: bool,
                 start_delay: float = 1.0, on_done=None):
        super().__init__('eco_replay')
        self.plan = plan
        self.rate = rate
        self.published = 0
        self.done = threading.Event()
        self._pubs = {topic: self.create_publisher(message_class(type_name), topic,
                                                   plan.qos[topic])
                      for topic, type_name in plan.types.items()}
        self._clock_pub = self.create_publisher(Clock, T.CLOCK, 10) if publish_clock else None
        self._start_delay = start_delay
        self._on_done = on_done
        self._thread = threading.Thread(target=self._run, name='replay', daemon=True)
        self._thread.start()

    def _publish_clock(self, ns: int):
        if self._clock_pub is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
            self._clock_pub.publish(msg)

    def _run(self):
        msgs = self.plan.messages
        offsets = schedule(msgs, self.rate)
        time.sleep(self._start_delay)  # let subscribers discover the publishers
        start = time.monotonic()
        first_ns = msgs[0].log_time_ns if msgs else 0
        for msg, offset in zip(msgs, offsets, strict=True):
            while True:
                wait = start + offset - time.monotonic()
                if wait <= 0:
                    break
                if self._clock_pub is not None:
                    elapsed = (time.monotonic() - start) * self.rate
                    self._publish_clock(first_ns + int(elapsed * 1e9))
                time.sleep(min(wait, 0.01))
            self._publish_clock(msg.log_time_ns)
            self._pubs[msg.topic].publish(msg.data)
            self.published += 1
        self.get_logger().info(f'replayed {self.published} messages')
        time.sleep(0.5)  # let reliable samples still in flight reach the subscribers
        self.done.set()
        if self._on_done:
            self._on_done()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='eco-replay', description=__doc__.split('\n')[0])
    p.add_argument('run', help='run directory or .mcap file')
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor (default 1)')
    p.add_argument('--topics', nargs='+', help='only these topics')
    p.add_argument('--clock', action='store_true', help='publish /clock with the recorded time')
    p.add_argument('--start-delay', type=float, default=1.0,
                   help='seconds to wait for subscribers before the first message')
    p.add_argument('--allow-truncated', action='store_true',
                   help='replay the readable chunks of a killed recording')
    return p


def main(args=None) -> int:
    import rclpy
    from rclpy.utilities import remove_ros_args

    argv = remove_ros_args(sys.argv if args is None else ['eco-replay', *args])[1:]
    ns = build_parser().parse_args(argv)
    if not ns.rate > 0:
        print('eco-replay: --rate must be positive', file=sys.stderr)
        return 2
    try:
        # with --clock we are the /clock source: a recorded /clock would fight ours
        plan = load_replay(ns.run, ns.topics, ns.allow_truncated,
                           frozenset({T.CLOCK}) if ns.clock else frozenset())
    except RunLoadError as err:
        print(f'eco-replay: {err}', file=sys.stderr)
        return 1
    if not plan.messages:
        print(f'eco-replay: nothing to replay in {ns.run}'
              + (f' on {", ".join(ns.topics)}' if ns.topics else ''), file=sys.stderr)
        return 1
    return run_node(lambda: ReplayNode(plan, ns.rate, ns.clock, ns.start_delay,
                                       on_done=rclpy.try_shutdown), args)


if __name__ == '__main__':
    raise SystemExit(main())
