"""eco-replay RUN [--rate r] [--topics ...] [--clock]: republish a recorded run.

Messages go out as recorded (raw CDR, never re-encoded) at the recorded spacing: message
k is published at start + (log_time_k - log_time_0) / rate of wall time.

QoS: each topic is offered the way `ros2 bag play` offers it (qos_profiles.playback_profile):
the recorded reliability and durability (so /spat stays transient-local), keep-last 10
history (discovery does not carry the original one), deadline, lifespan and liveliness only
where the recording had them set. `--qos-profile-overrides-path FILE` (rosbag2's format:
topic -> profile) replaces that per topic.

Start: no message goes out before the subscribers it is meant for have matched (a fixed
delay races discovery on a loaded host, and a reliable message sent before the match is
lost to that subscriber). `--wait-for-subscribers TOPIC[=N] ...` names them: publishing
starts once the publisher of each TOPIC has matched N (default 1) subscriptions, and after
`--wait-timeout` s without that eco-replay exits 1 naming each topic still short, with the
subscribers the graph shows on it. Bare `--wait-for-subscribers` means every replayed
topic needs 1. In any case it waits until every QoS-compatible subscriber already in the
graph has matched (that part only notes a timeout and goes on). `--start-delay` (default
1 s, 0 with --wait-for-subscribers) is a minimum wait before that check: without a named
subscriber it is the only time late subscribers get to appear.
End: the last message is followed by a wait (at most END_ACK_TIMEOUT_S) until every
reliable subscriber has acknowledged every message, not a fixed sleep.

Time: with --clock, /clock carries the recorded time: at the first message's time during
the wait before the start (so nodes with use_sim_time start on the recording's clock before any data
arrives), before a message whenever it is more than CLOCK_STEP_NS ahead of the last clock,
and at 100 Hz of wall time in between. A recorded /clock is then not replayed.

V2X: with --v2x-to HOST:PORT, the recorded /v2x/raw datagrams (v2x_bridge_node's record of
every UDP datagram it received: eco_common.v2x_raw) are sent again as UDP datagrams, the
`data` bytes exactly, to HOST:PORT, each at its recorded receive time (the label's, the
bridge's clock) on the recording's timeline, instead of being published; the recorded /spat
and /v2x/status are not published, since the bridge under test makes them. The bridge must
run on the recording's clock (use_sim_time, and --clock here): its clock check judges the
recorded message times against its own. /clock is then set to a datagram's receive time
V2X_CLOCK_LEAD_S of wall time before the datagram is sent, so the bridge stamps it with the
recorded receive time unless it reads it late; the start waits for at least one /clock
subscriber (and every one in the graph; `--wait-for-subscribers /clock` makes it a
requirement) and keeps /clock at the start V2X_CLOCK_SETTLE_S longer.

Exit codes (one line on stderr, no traceback): see Exit.
"""
from __future__ import annotations

import argparse
import dataclasses
import socket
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
from eco_common.v2x_raw import RawLabelError, parse_label
from rclpy.node import Node
from rclpy.qos import QoSProfile

from eco_common import topics as T
from eval_recorder import qos_profiles

CLOCK_STEP_NS = 10_000_000       # /clock is republished once data runs 10 ms ahead of it
CLOCK_FILL_PERIOD_S = 0.01       # ... and at 100 Hz of wall time between messages
END_ACK_TIMEOUT_S = 10.0         # the most the end waits for reliable acknowledgements
DEFAULT_WAIT_TIMEOUT_S = 30.0    # --wait-timeout
GRAPH_CHECK_PERIOD_S = 0.05      # how often the wait looks at the matches
# --v2x-to --clock: /clock reaches a datagram's receive time this much wall time before the
# datagram is sent, so the bridge has it when the datagram arrives (not the clock before)
V2X_CLOCK_LEAD_S = 0.01
V2X_CLOCK_SETTLE_S = 0.3         # ... and /clock stays at the start this long once matched
RAW_TYPE = 'std_msgs/msg/UInt8MultiArray'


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
    # --v2x-to: the (host, port) the /v2x/raw messages go to as UDP datagrams; their
    # `data` is then the datagram and their log time its recorded receive time
    v2x_to: tuple[str, int] | None = None

    def is_datagram(self, message: RawMessage) -> bool:
        return self.v2x_to is not None and message.topic == T.V2X_RAW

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


def parse_subscriber_wait(items: list[str] | None) -> dict[str, int] | None:
    """`--wait-for-subscribers TOPIC[=N] ...` -> {topic: N}; {} for the bare flag."""
    if items is None:
        return None
    out: dict[str, int] = {}
    for item in items:
        topic, sep, count = item.partition('=')
        if not topic.startswith('/') or (sep and not count.isdigit()):
            raise CliError(Exit.USAGE, f'--wait-for-subscribers {item!r}: expected /topic or '
                                       '/topic=N (N a whole number)')
        out[topic] = int(count) if sep else 1
    return out


def subscriber_shortfall(required: dict[str, int], matched: dict[str, int],
                         in_graph: dict[str, list[str]]) -> list[str]:
    """One text per topic whose publisher matched fewer subscriptions than it must.

    required: topic -> subscriptions the publisher must have matched; matched: what it has
    (publisher.get_subscription_count()); in_graph: topic -> the nodes the graph shows
    subscribing with a compatible QoS (who is expected, named in the text).
    """
    short = []
    for topic in sorted(required):
        need, have = required[topic], matched.get(topic, 0)
        if have < need:
            nodes = in_graph.get(topic, [])
            short.append(f'{topic} matched {have} of {need} subscriber(s) (in the graph: '
                         f'{", ".join(nodes) if nodes else "none"})')
    return short


def parse_remaps(items: list[str] | None) -> dict[str, str]:
    out = {}
    for item in items or []:
        old, sep, new = item.partition(':=')
        if not sep or not old.startswith('/') or not new.startswith('/'):
            raise CliError(Exit.USAGE, f'--remap {item!r}: expected /from:=/to')
        out[old] = new
    return out


def parse_address(text: str) -> tuple[str, int]:
    """--v2x-to HOST:PORT ([v6]:PORT too) -> (host, port); CliError(USAGE) otherwise."""
    host, sep, port = text.rpartition(':')
    host = host[1:-1] if host.startswith('[') and host.endswith(']') else host
    if not sep or not host or not port.isdigit() or not 0 < int(port) <= 65535:
        raise CliError(Exit.USAGE, f'--v2x-to {text!r}: expected HOST:PORT, e.g. '
                                   '127.0.0.1:4400 (the port 1..65535)')
    try:
        socket.getaddrinfo(host, int(port), type=socket.SOCK_DGRAM)
    except (OSError, UnicodeError) as err:
        raise CliError(Exit.USAGE, f'--v2x-to {text!r}: host {host!r} does not resolve '
                                   f'({err})') from None
    return host, int(port)


def raw_datagram(message: RawMessage) -> RawMessage:
    """A recorded /v2x/raw message as the datagram to send: `data` the datagram bytes, the
    log time its receive time from the label; CliError(ERROR) for one that does not read."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import UInt8MultiArray
    where = f'{message.topic} message at log time {message.log_time_ns} ns'
    if message.type_name != RAW_TYPE:
        raise CliError(Exit.ERROR, f'{where} has type {message.type_name}, expected {RAW_TYPE}')
    try:
        msg = deserialize_message(message.data, UInt8MultiArray)
    except RuntimeError as err:
        raise CliError(Exit.ERROR, f'{where} does not deserialize: {err}') from None
    try:
        if not msg.layout.dim:
            raise RawLabelError('no layout dimension, so no label')
        raw = parse_label(msg.layout.dim[0].label, bytes(msg.data))
    except RawLabelError as err:
        raise CliError(Exit.ERROR, f'{where}: {err}') from None
    return dataclasses.replace(message, log_time_ns=raw.receive_ns, data=raw.data)


def load_replay(path: str, topics: list[str] | None = None, allow_truncated: bool = False,
                exclude: frozenset[str] | set[str] = frozenset(),
                overrides: dict[str, QoSProfile] | None = None,
                remap: dict[str, str] | None = None,
                v2x_to: tuple[str, int] | None = None) -> ReplayPlan:
    """Everything to replay `path`; CliError (with its exit code) when it cannot be.

    v2x_to: the /v2x/raw messages become datagrams for that address (RawMessages whose data
    is the datagram and log time the receive time), whatever `topics` says; the recorded
    /spat and /v2x/status are left out. A recording without /v2x/raw is a usage error."""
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
    if v2x_to is not None:
        if not any(m.topic == T.V2X_RAW for m in messages):
            raise CliError(Exit.USAGE, f'--v2x-to: {path} has no {T.V2X_RAW} datagrams to '
                           f'send (v2x_bridge_node records them; the recording has '
                           f'{", ".join(sorted(recorded)) or "no topics"})')
        wanted = (wanted | {T.V2X_RAW}) - {T.SPAT, T.V2X_STATUS}
    messages = [m for m in messages if m.topic in wanted and m.topic not in exclude]
    if v2x_to is not None:
        messages = [raw_datagram(m) if m.topic == T.V2X_RAW else m for m in messages]
    messages.sort(key=lambda m: m.log_time_ns)
    types: dict[str, str] = {}
    for m in messages:
        if v2x_to is not None and m.topic == T.V2X_RAW:
            continue  # sent, not published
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
    return ReplayPlan(messages, qos, types, {t: remap.get(t, t) for t in types}, notes,
                      v2x_to)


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
                 ready_timeout: float = DEFAULT_WAIT_TIMEOUT_S,
                 progress: Progress | None = None,
                 wait_for: dict[str, int] | None = None):
        """wait_for: published topic name -> subscriptions that must have matched before
        the first message ({} : 1 on every topic); a shortfall after ready_timeout sets
        ready_failed and `ready_failure`. Subscribers the graph already shows are always
        waited for; without wait_for their shortfall is only noted (`notes`)."""
        super().__init__('eco_replay')
        self.plan = plan
        self.rate = rate
        self.published = 0
        self.ready_failed = False
        self.ready_failure = ''
        self.exit_code = 0
        self.notes: list[str] = []
        self.done = threading.Event()
        self.stopping = threading.Event()
        self._pubs = {}
        for topic, type_name in plan.types.items():
            try:
                cls = message_class(type_name)
            except DefinitionError as err:
                raise CliError(Exit.ERROR, f'topic {topic}: {err}') from None
            self._pubs[topic] = self.create_publisher(cls, plan.names[topic], plan.qos[topic])
        self._udp: socket.socket | None = None
        self._udp_address = None
        self.sent = 0                    # datagrams sent (--v2x-to)
        self.send_failures = 0
        self._send_error = ''
        if plan.v2x_to is not None:
            family, _, _, _, address = socket.getaddrinfo(*plan.v2x_to,
                                                          type=socket.SOCK_DGRAM)[0]
            self._udp = socket.socket(family, socket.SOCK_DGRAM)
            self._udp_address = address
        self._clock_pub = None
        if publish_clock:
            from rosgraph_msgs.msg import Clock
            self._clock_msg = Clock()
            self._clock_pub = self.create_publisher(Clock, T.CLOCK, 10)
        self._last_clock_ns = -1
        self._start_delay = start_delay
        self._ready = ready
        self._ready_timeout = ready_timeout
        self._wait_for = wait_for
        if wait_for:
            unknown = sorted(set(wait_for) - set(plan.names.values()) - set(plan.names)
                             - ({T.CLOCK} if publish_clock else set()))
            if unknown:
                raise CliError(Exit.MISSING_TOPIC, f'--wait-for-subscribers: '
                               f'{", ".join(unknown)} is not replayed (replayed: '
                               f'{", ".join(sorted(plan.names.values()))})')
        self._on_done = on_done
        self.progress = progress
        self._thread = threading.Thread(target=self._run, name='replay', daemon=True)
        self._thread.start()

    def _publish_clock(self, ns: int):
        # never backwards: --v2x-to sets it ahead of the fill (V2X_CLOCK_LEAD_S)
        if self._clock_pub is not None and ns > self._last_clock_ns:
            self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(ns, 1_000_000_000)
            self._clock_pub.publish(self._clock_msg)
            self._last_clock_ns = ns

    def _by_published_name(self) -> dict[str, object]:
        return {self.plan.names[topic]: pub for topic, pub in self._pubs.items()}

    def subscriber_shortfall(self) -> list[str]:
        """What is still to match before the first message (texts naming the topics)."""
        from rclpy.qos import QoSCompatibility, qos_check_compatible
        by_name = self._by_published_name()
        recorded_name = {v: k for k, v in self.plan.names.items()}
        required: dict[str, int] = {}
        matched: dict[str, int] = {}
        in_graph: dict[str, list[str]] = {}
        for name, pub in by_name.items():
            offered = self.plan.qos[recorded_name[name]]
            nodes = [f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                     for i in self.get_subscriptions_info_by_topic(name)
                     if qos_check_compatible(offered, i.qos_profile)[0]
                     != QoSCompatibility.ERROR]
            in_graph[name] = nodes
            matched[name] = pub.get_subscription_count()
            asked = 0
            if self._wait_for is not None:
                asked = self._wait_for.get(name, self._wait_for.get(recorded_name[name], 0)) \
                    if self._wait_for else 1
            required[name] = max(asked, len(nodes))
        asked = (self._wait_for or {}).get(T.CLOCK, 0)
        if self._clock_pub is not None and (asked or self._udp is not None):
            # named, or --v2x-to: a bridge on use_sim_time without a /clock yet stamps the
            # datagrams at time 0, so at least one /clock subscriber is waited for (without
            # --wait-for-subscribers /clock, a timeout is only noted)
            nodes = [f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                     for i in self.get_subscriptions_info_by_topic(T.CLOCK)]
            in_graph[T.CLOCK] = nodes
            matched[T.CLOCK] = self._clock_pub.get_subscription_count()
            required[T.CLOCK] = max(asked, len(nodes), 1)
        return subscriber_shortfall(required, matched, in_graph)

    def _wait_before_start(self, first_ns: int) -> bool:
        """Start delay, then until every subscriber has matched and `ready(node)`, bounded
        by the ready timeout; /clock sits at the first message meanwhile."""
        t_end = time.monotonic() + self._start_delay
        deadline = t_end + self._ready_timeout
        short, next_check = ['start delay'], t_end
        while True:
            now = time.monotonic()
            self._publish_clock(first_ns)
            self._last_clock_ns = -1  # keep repeating it for late subscribers
            if now >= next_check:  # the graph queries cost more than a /clock message
                short, next_check = self.subscriber_shortfall(), now + GRAPH_CHECK_PERIOD_S
            ready = not short and (self._ready is None or self._ready(self))
            if ready:
                self._settle_clock(first_ns)
                return True
            if self.stopping.is_set():
                return False
            if now >= deadline:
                if short and self._wait_for is None and (self._ready is None
                                                         or self._ready(self)):
                    # only subscribers nobody asked for: say so and replay as before
                    self.notes.append(f'after {self._ready_timeout:g} s, starting without: '
                                      + '; '.join(short))
                    self._settle_clock(first_ns)
                    return True
                self.ready_failure = (f'after {self._start_delay + self._ready_timeout:g} s '
                                      'still waiting for subscribers: ' + '; '.join(short)
                                      if short else f'not ready after '
                                      f'{self._start_delay + self._ready_timeout:g} s')
                return False
            time.sleep(CLOCK_FILL_PERIOD_S)

    def _settle_clock(self, first_ns: int):
        """--v2x-to --clock: /clock at the start for V2X_CLOCK_SETTLE_S more, since our
        writer may see a subscriber before that subscriber sees it (and drops what we send
        until then); a datagram stamped before its bridge has any /clock is stamped 0."""
        if self._clock_pub is None or self._udp is None:
            return
        end = time.monotonic() + V2X_CLOCK_SETTLE_S
        while time.monotonic() < end and not self.stopping.is_set():
            self._last_clock_ns = -1
            self._publish_clock(first_ns)
            time.sleep(CLOCK_FILL_PERIOD_S)

    def _wait_for_acknowledgements(self):
        """Until every reliable subscriber has acknowledged every message (bounded)."""
        from rclpy.duration import Duration
        from rclpy.qos import ReliabilityPolicy
        deadline = time.monotonic() + END_ACK_TIMEOUT_S
        for topic, pub in self._pubs.items():
            if self.plan.qos[topic].reliability != ReliabilityPolicy.RELIABLE:
                continue
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(seconds=left)):
                self.notes.append(f'{self.plan.names[topic]}: not every reliable subscriber '
                                  f'acknowledged within {END_ACK_TIMEOUT_S:g} s')
                return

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
            self.exit_code = Exit.ERROR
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
            if self.plan.is_datagram(msg):
                self._send(msg)
            else:
                if msg.log_time_ns - self._last_clock_ns > CLOCK_STEP_NS:
                    self._publish_clock(msg.log_time_ns)
                self._pubs[msg.topic].publish(msg.data)
            self.published += 1
            if self.progress is not None:
                self.progress.update((msg.log_time_ns - first_ns) * 1e-9, self.published,
                                     final=self.published == total)
        self._publish_clock(msgs[-1].log_time_ns if msgs else 0)
        self._wait_for_acknowledgements()
        if self.send_failures:
            self.notes.append(f'{self.send_failures} of {self.sent + self.send_failures} '
                              f'datagrams could not be sent to {self._udp_address}: '
                              f'{self._send_error}')

    def _send(self, msg: RawMessage):
        """One recorded datagram to --v2x-to, /clock at its receive time just before."""
        if self._clock_pub is not None and msg.log_time_ns > self._last_clock_ns:
            self._publish_clock(msg.log_time_ns)
            time.sleep(V2X_CLOCK_LEAD_S)
        try:
            self._udp.sendto(msg.data, self._udp_address)
            self.sent += 1
        except OSError as err:
            self.send_failures += 1
            self._send_error = err.strerror or str(err)

    def close(self):
        """Stop publishing before the node goes (run_node calls this on Ctrl-C too)."""
        self.stopping.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        if self._udp is not None:
            self._udp.close()


def add_replay_arguments(p: argparse.ArgumentParser) -> None:
    """The options eco-replay and eco-replan share."""
    p.add_argument('run', help='run directory or .mcap file')
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor (default 1)')
    p.add_argument('--start-delay', type=float, default=None,
                   help='minimum seconds before the first message (default 1, 0 with '
                        '--wait-for-subscribers); subscribers in the graph are waited for '
                        'after it in any case')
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
    p.add_argument('--wait-for-subscribers', nargs='*', metavar='TOPIC[=N]',
                   help='start once each TOPIC (the published name; /clock with --clock) has '
                        'matched N subscribers (default 1; no TOPIC: every replayed topic); '
                        'exit 1 naming who is missing after --wait-timeout')
    p.add_argument('--wait-timeout', type=float, default=DEFAULT_WAIT_TIMEOUT_S,
                   help=f'seconds subscribers get to match (default {DEFAULT_WAIT_TIMEOUT_S:g})')
    p.add_argument('--exclude-topics', nargs='+', default=[], help='never these topics')
    p.add_argument('--clock', action='store_true', help='publish /clock with the recorded time')
    p.add_argument('--qos-profile-overrides-path', metavar='FILE',
                   help="YAML topic -> QoS profile (rosbag2's format) used instead of the "
                        'recorded offers')
    p.add_argument('--remap', nargs='+', metavar='FROM:=TO', help='publish a topic under '
                   'another name, e.g. /planning/trajectory:=/recorded/planning/trajectory')
    p.add_argument('--v2x-to', metavar='HOST:PORT',
                   help='send the recorded /v2x/raw datagrams (the bytes, at their recorded '
                        'receive times) over UDP to a V2X bridge under test, which makes '
                        '/spat: the recorded /spat and /v2x/status are not published. Run the '
                        'bridge with use_sim_time and pass --clock, or its clock check '
                        'refuses the recorded message times')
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
    if plan.v2x_to is not None:
        print(f'eco-replay: --v2x-to {ns.v2x_to}: {plan.counts().get(T.V2X_RAW, 0)} recorded '
              f'{T.V2X_RAW} datagrams go out as UDP at their recorded receive times; the '
              f'recorded {T.SPAT} and {T.V2X_STATUS} are not published (the bridge under test '
              'makes them)', file=sys.stderr)
        if not ns.clock:
            print('eco-replay: note: without --clock a bridge on its own clock refuses these '
                  "datagrams (clock_offset: their message times are the recording's); run it "
                  'with use_sim_time and pass --clock', file=sys.stderr)
    progress = Progress('eco-replay', plan.duration_s, len(plan.messages), ns.rate)
    nodes: list[ReplayNode] = []

    def make_node() -> ReplayNode:
        nodes.append(ReplayNode(plan, ns.rate, ns.clock, start_delay(ns),
                                on_done=rclpy.try_shutdown, progress=progress,
                                ready_timeout=ns.wait_timeout, wait_for=ns.wait_for))
        return nodes[-1]
    try:
        code = run_node(make_node, args)
    except CliError as err:
        print(f'eco-replay: {err}', file=sys.stderr)
        return err.code
    for node in nodes:
        for note in node.notes:
            print(f'eco-replay: note: {note}', file=sys.stderr)
        if node.ready_failure:
            print(f'eco-replay: {node.ready_failure}', file=sys.stderr)
    return code


def start_delay(ns) -> float:
    """--start-delay, or its default: 1 s, 0 when the subscribers are named."""
    if ns.start_delay is not None:
        return ns.start_delay
    return 0.0 if getattr(ns, 'wait_for', None) is not None else 1.0


def _plan_from_args(ns) -> ReplayPlan:
    if not ns.rate > 0:
        raise CliError(Exit.USAGE, '--rate must be positive')
    if ns.start_delay is not None and ns.start_delay < 0:
        raise CliError(Exit.USAGE, '--start-delay must not be negative')
    if not ns.wait_timeout > 0:
        raise CliError(Exit.USAGE, '--wait-timeout must be positive')
    ns.wait_for = parse_subscriber_wait(ns.wait_for_subscribers)
    overrides = None
    if ns.qos_profile_overrides_path:
        try:
            overrides = qos_profiles.load_overrides(ns.qos_profile_overrides_path)
        except QosYamlError as err:
            raise CliError(Exit.USAGE, f'--qos-profile-overrides-path: {err}') from None
    exclude = set(ns.exclude_topics)
    if ns.clock:
        exclude.add(T.CLOCK)  # we are the /clock source: a recorded /clock would fight ours
    v2x_to = parse_address(ns.v2x_to) if ns.v2x_to else None
    plan = load_replay(ns.run, ns.topics, ns.allow_truncated, frozenset(exclude), overrides,
                       parse_remaps(ns.remap), v2x_to)
    if not plan.messages:
        raise CliError(Exit.MISSING_TOPIC, f'nothing to replay in {ns.run}'
                       + (f' on {", ".join(ns.topics)}' if ns.topics else ''))
    return plan


if __name__ == '__main__':
    raise SystemExit(main())
