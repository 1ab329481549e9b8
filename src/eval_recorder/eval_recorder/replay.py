"""eco-replay RUN [--rate r] [--topics ...] [--clock]: republish a recorded run.

Messages go out as recorded (raw CDR, never re-encoded) at the recorded spacing: message
k is published at start + (log_time_k - log_time_0) / rate of wall time.

QoS: each topic is offered the way `ros2 bag play` offers it (qos_profiles.playback_profile):
the recorded reliability and durability (so /spat stays transient-local), keep-last 10
history (discovery does not carry the original one), deadline, lifespan and liveliness only
where the recording had them set. `--qos-profile-overrides-path FILE` (rosbag2's format:
topic -> profile) replaces that per topic.

Time: with --clock, /clock carries the recorded time: at the first message's time during
the start delay (so nodes with use_sim_time start on the recording's clock before any data
arrives), before a message whenever it is more than CLOCK_STEP_NS ahead of the last clock,
and at 100 Hz of wall time in between. A recorded /clock is then not replayed.

Exit codes (one line on stderr, no traceback): see Exit.
"""
from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum

from eco_bag.bag_reader import RawMessage, RunLoadError, channel_offers, read_raw, resolve_files
from eco_bag.msg_definitions import DefinitionError, message_class
from eco_bag.qos_yaml import QosYamlError
from eco_common.node_main import run_node
from rclpy.node import Node
from rclpy.qos import QoSProfile

from eco_common import topics as T
from eval_recorder import qos_profiles

CLOCK_STEP_NS = 10_000_000       # /clock is republished once data runs 10 ms ahead of it
CLOCK_FILL_PERIOD_S = 0.01       # ... and at 100 Hz of wall time between messages


class Exit(IntEnum):
    """Exit codes of eco-replay and eco-replan (docs/packages/eval_recorder.md)."""
    OK = 0
    ERROR = 1            # unreadable run, a node that would not start or died
    USAGE = 2            # bad arguments, override file or parameters
    TRUNCATED = 3        # a bag file the recorder did not finish: `eco-bag recover RUN`
    MISSING_TOPIC = 4    # a topic that is asked for (or needed) is not in the recording
    UNKNOWN_PLUGIN = 5   # eco-replan --planner names no installed planner plugin
    REGRESSION = 6       # eco-replan --fail-on-red: a new plan crosses on red


class CliError(Exception):
    """A failure that ends a CLI with `code` and one line of explanation."""

    def __init__(self, code: Exit, message: str):
        super().__init__(message)
        self.code = code


def run_load_failure(err: RunLoadError, run: str) -> CliError:
    """The CLI error for a bag that cannot be read; a torn file names the repair."""
    text = str(err)
    if 'truncated MCAP' in text:
        if 'eco-bag recover' not in text:  # bag_reader names the repair itself
            text += f'; repair it with `eco-bag recover {run}` (or pass --allow-truncated)'
        return CliError(Exit.TRUNCATED, text)
    return CliError(Exit.ERROR, text)


@dataclass(frozen=True)
class ReplayPlan:
    messages: list[RawMessage]
    qos: dict[str, QoSProfile]           # by recorded topic
    types: dict[str, str]                # by recorded topic
    names: dict[str, str]                # recorded topic -> topic published on (remaps)
    notes: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        if not self.messages:
            return 0.0
        return (self.messages[-1].log_time_ns - self.messages[0].log_time_ns) * 1e-9

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for m in self.messages:
            out[m.topic] = out.get(m.topic, 0) + 1
        return out


def schedule(messages: list[RawMessage], rate: float) -> list[float]:
    """Wall-clock offsets (s) from the start at which each message is published."""
    if not messages:
        return []
    first = messages[0].log_time_ns
    return [(m.log_time_ns - first) * 1e-9 / rate for m in messages]


def parse_remaps(items: list[str] | None) -> dict[str, str]:
    out = {}
    for item in items or []:
        old, sep, new = item.partition(':=')
        if not sep or not old.startswith('/') or not new.startswith('/'):
            raise CliError(Exit.USAGE, f'--remap {item!r}: expected /from:=/to')
        out[old] = new
    return out


def load_replay(path: str, topics: list[str] | None = None, allow_truncated: bool = False,
                exclude: frozenset[str] | set[str] = frozenset(),
                overrides: dict[str, QoSProfile] | None = None,
                remap: dict[str, str] | None = None) -> ReplayPlan:
    """Everything to replay `path`; CliError (with its exit code) when it cannot be."""
    messages: list[RawMessage] = []
    offers: dict[str, list[dict]] = {}
    notes: list[str] = []
    try:
        for f in resolve_files(path):
            msgs, _meta, torn = read_raw(f, allow_truncated)
            if torn:
                notes.append(f'{f.name} is truncated: replaying its {len(msgs)} readable '
                             'messages')
            messages.extend(msgs)
            for topic, offered in channel_offers(f).items():
                offers.setdefault(topic, offered)
    except RunLoadError as err:
        raise run_load_failure(err, path) from None
    except QosYamlError as err:
        raise CliError(Exit.ERROR, str(err)) from None
    recorded = {m.topic for m in messages} | set(offers)
    missing = [t for t in topics or [] if t not in recorded]
    if missing:
        raise CliError(Exit.MISSING_TOPIC,
                       f'{path}: no topic {", ".join(missing)} in the recording (it has '
                       f'{", ".join(sorted(recorded)) or "no topics"})')
    wanted = set(topics) if topics else recorded
    messages = [m for m in messages if m.topic in wanted and m.topic not in exclude]
    messages.sort(key=lambda m: m.log_time_ns)
    types: dict[str, str] = {}
    for m in messages:
        types.setdefault(m.topic, m.type_name)
    qos: dict[str, QoSProfile] = {}
    remap = remap or {}
    overrides = overrides or {}
    for topic in types:
        name = remap.get(topic, topic)
        if topic in overrides or name in overrides:
            qos[topic] = overrides.get(topic) or overrides[name]
            continue
        try:
            qos[topic], warning = qos_profiles.playback_profile(offers.get(topic, []), topic)
        except QosYamlError as err:
            raise CliError(Exit.ERROR, f'{path}: {err}') from None
        if warning:
            notes.append(warning)
    return ReplayPlan(messages, qos, types, {t: remap.get(t, t) for t in types}, notes)


class Progress:
    """One progress line: rewritten in place on a terminal, a plain line every few s else."""

    def __init__(self, prog: str, total_s: float, total_messages: int, rate: float,
                 stream=None, every_s: float = 5.0):
        self.prog, self.total_s, self.total_messages, self.rate = prog, total_s, \
            total_messages, rate
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.every_s = 0.25 if self.tty else every_s
        self._last = -1e9
        self.extra: Callable[[], str] | None = None

    def text(self, done_s: float, published: int) -> str:
        share = 100.0 * done_s / self.total_s if self.total_s > 0 else 100.0
        line = (f'{self.prog}: {done_s:6.1f}/{self.total_s:.1f} s recorded ({share:3.0f} %), '
                f'{published}/{self.total_messages} messages at {self.rate:g}x')
        return line + (f', {self.extra()}' if self.extra else '')

    def update(self, done_s: float, published: int, final: bool = False):
        now = time.monotonic()
        if not final and now - self._last < self.every_s:
            return
        self._last = now
        line = self.text(done_s, published)
        if self.tty:
            self.stream.write('\r\033[K' + line + ('\n' if final else ''))
        else:
            self.stream.write(line + '\n')
        self.stream.flush()


class ReplayNode(Node):
    """Publishes a ReplayPlan on its own thread; `done` is set when the last one is out."""

    def __init__(self, plan: ReplayPlan, rate: float, publish_clock: bool,
                 start_delay: float = 1.0, on_done=None,
                 ready: Callable[[Node], bool] | None = None,
                 ready_timeout: float = 30.0, progress: Progress | None = None):
        super().__init__('eco_replay')
        self.plan = plan
        self.rate = rate
        self.published = 0
        self.ready_failed = False
        self.done = threading.Event()
        self.stopping = threading.Event()
        self._pubs = {}
        for topic, type_name in plan.types.items():
            try:
                cls = message_class(type_name)
            except DefinitionError as err:
                raise CliError(Exit.ERROR, f'topic {topic}: {err}') from None
            self._pubs[topic] = self.create_publisher(cls, plan.names[topic], plan.qos[topic])
        self._clock_pub = None
        if publish_clock:
            from rosgraph_msgs.msg import Clock
            self._clock_msg = Clock()
            self._clock_pub = self.create_publisher(Clock, T.CLOCK, 10)
        self._last_clock_ns = -1
        self._start_delay = start_delay
        self._ready = ready
        self._ready_timeout = ready_timeout
        self._on_done = on_done
        self.progress = progress
        self._thread = threading.Thread(target=self._run, name='replay', daemon=True)
        self._thread.start()

    def _publish_clock(self, ns: int):
        if self._clock_pub is not None and ns != self._last_clock_ns:
            self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(ns, 1_000_000_000)
            self._clock_pub.publish(self._clock_msg)
            self._last_clock_ns = ns

    def _wait_before_start(self, first_ns: int) -> bool:
        """Start delay, then until `ready(node)` (bounded); /clock sits at the first message."""
        t_end = time.monotonic() + self._start_delay
        deadline = t_end + self._ready_timeout
        while True:
            now = time.monotonic()
            self._publish_clock(first_ns)
            self._last_clock_ns = -1  # keep repeating it for late subscribers
            if now >= t_end and (self._ready is None or self._ready(self)):
                return True
            if now >= deadline or self.stopping.is_set():
                return False
            time.sleep(CLOCK_FILL_PERIOD_S)

    def _run(self):
        try:
            self._replay()
        finally:
            self.done.set()
            if self._on_done:
                self._on_done()

    def _replay(self):
        msgs = self.plan.messages
        offsets = schedule(msgs, self.rate)
        first_ns = msgs[0].log_time_ns if msgs else 0
        if not self._wait_before_start(first_ns):
            self.ready_failed = True
            return
        start = time.monotonic()
        total = len(msgs)
        for msg, offset in zip(msgs, offsets, strict=True):
            if self.stopping.is_set():
                return
            while True:
                wait = start + offset - time.monotonic()
                if wait <= 0:
                    break
                if self._clock_pub is not None:
                    elapsed_ns = int((time.monotonic() - start) * self.rate * 1e9)
                    self._publish_clock(min(first_ns + elapsed_ns, msg.log_time_ns))
                time.sleep(min(wait, CLOCK_FILL_PERIOD_S))
            if msg.log_time_ns - self._last_clock_ns > CLOCK_STEP_NS:
                self._publish_clock(msg.log_time_ns)
            self._pubs[msg.topic].publish(msg.data)
            self.published += 1
            if self.progress is not None:
                self.progress.update((msg.log_time_ns - first_ns) * 1e-9, self.published,
                                     final=self.published == total)
        self._publish_clock(msgs[-1].log_time_ns if msgs else 0)
        time.sleep(0.5)  # let reliable samples still in flight reach the subscribers

    def close(self):
        """Stop publishing before the node goes (run_node calls this on Ctrl-C too)."""
        self.stopping.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)


def add_replay_arguments(p: argparse.ArgumentParser) -> None:
    """The options eco-replay and eco-replan share."""
    p.add_argument('run', help='run directory or .mcap file')
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor (default 1)')
    p.add_argument('--start-delay', type=float, default=1.0,
                   help='seconds to wait for subscribers before the first message')
    p.add_argument('--allow-truncated', action='store_true',
                   help="replay the readable chunks of a killed recording (else: exit 3, "
                        "repair it with 'eco-bag recover RUN')")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='eco-replay', description=__doc__.split('\n')[0],
        epilog='exit codes: 0 done, 1 error, 2 bad arguments, 3 truncated bag (run '
               "'eco-bag recover RUN'), 4 missing topic")
    add_replay_arguments(p)
    p.add_argument('--topics', nargs='+', help='only these topics')
    p.add_argument('--exclude-topics', nargs='+', default=[], help='never these topics')
    p.add_argument('--clock', action='store_true', help='publish /clock with the recorded time')
    p.add_argument('--qos-profile-overrides-path', metavar='FILE',
                   help="YAML topic -> QoS profile (rosbag2's format) used instead of the "
                        'recorded offers')
    p.add_argument('--remap', nargs='+', metavar='FROM:=TO', help='publish a topic under '
                   'another name, e.g. /planning/trajectory:=/recorded/planning/trajectory')
    return p


def main(args=None) -> int:
    import rclpy
    from rclpy.utilities import remove_ros_args

    argv = remove_ros_args(sys.argv if args is None else ['eco-replay', *args])[1:]
    ns = build_parser().parse_args(argv)
    try:
        plan = _plan_from_args(ns)
    except CliError as err:
        print(f'eco-replay: {err}', file=sys.stderr)
        return err.code
    for note in plan.notes:
        print(f'eco-replay: note: {note}', file=sys.stderr)
    progress = Progress('eco-replay', plan.duration_s, len(plan.messages), ns.rate)
    try:
        return run_node(lambda: ReplayNode(plan, ns.rate, ns.clock, ns.start_delay,
                                           on_done=rclpy.try_shutdown, progress=progress),
                        args)
    except CliError as err:
        print(f'eco-replay: {err}', file=sys.stderr)
        return err.code


def _plan_from_args(ns) -> ReplayPlan:
    if not ns.rate > 0:
        raise CliError(Exit.USAGE, '--rate must be positive')
    if ns.start_delay < 0:
        raise CliError(Exit.USAGE, '--start-delay must not be negative')
    overrides = None
    if ns.qos_profile_overrides_path:
        try:
            overrides = qos_profiles.load_overrides(ns.qos_profile_overrides_path)
        except QosYamlError as err:
            raise CliError(Exit.USAGE, f'--qos-profile-overrides-path: {err}') from None
    exclude = set(ns.exclude_topics)
    if ns.clock:
        exclude.add(T.CLOCK)  # we are the /clock source: a recorded /clock would fight ours
    plan = load_replay(ns.run, ns.topics, ns.allow_truncated, frozenset(exclude), overrides,
                       parse_remaps(ns.remap))
    if not plan.messages:
        raise CliError(Exit.MISSING_TOPIC, f'nothing to replay in {ns.run}'
                       + (f' on {", ".join(ns.topics)}' if ns.topics else ''))
    return plan


if __name__ == '__main__':
    raise SystemExit(main())
