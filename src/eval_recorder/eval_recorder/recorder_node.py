"""eval_recorder_node: records the graph's topics to a rosbag2-compatible MCAP bag.

Thin node over `recording.RecordingThread` and `eco_bag.mcap_bag.BagWriter`:
- raw subscriptions: the CDR bytes go to disk as received, never re-encoded;
- discovery every 0.5 s picks up new topics (all of them when `topics` is empty);
- the subscription QoS is adapted to the publishers' offers like rosbag2 does (reliable /
  transient-local only when every publisher offers it), with a deep history;
- one callback drains every message waiting on its subscription, so a 5 kHz topic does
  not pay the executor's wait-set cost per message;
- log_time is the receive time (rmw's reception stamp on wall time, the node clock under
  use_sim_time), publish_time the publisher's source timestamp.
Shutdown: the first SIGINT/SIGTERM finishes the bag, later ones are ignored while it
does (eco_common.shutdown), so a terminal Ctrl-C plus the supervisor's own SIGINT still
leave an indexed run.mcap and a true metadata.yaml. A failed file (ENOSPC, EIO) is
reported once on /rosout at ERROR, and the process then exits with WRITE_FAILED_EXIT.
Stored with the bag: the test card (attachment card.yaml + metadata 'eco_card'), every
parameter of this node and, when `parameters_file` is given, that file (metadata
'eco_parameters' + attachment parameters.yaml).
"""
from __future__ import annotations

import datetime as dt
import os
import time
from pathlib import Path

import yaml
from eco_bag.mcap_bag import COMPRESSIONS, BagError, BagOptions, BagWriter, TopicInfo
from eco_bag.msg_definitions import DefinitionError, message_class, message_definition
from eco_common.node_main import run_node
from eco_common.params import ParameterError, ParamSpec, declare_all
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from eval_recorder.qos_profiles import profile_to_dict
from eval_recorder.recording import WRITE_FAILED_EXIT, RecordingThread, SequenceGaps


def _existing_file_or_empty(value) -> str | None:
    if value and not Path(value).is_file():
        return f'{value} is not a readable file'
    return None


def _string_list(value) -> str | None:
    if not all(isinstance(v, str) for v in value):
        return 'must be a list of strings'
    return None


PARAMS = [
    ParamSpec('output_dir', '', 'Bag directory; empty: runs/<UTC time>-recording'),
    ParamSpec('topics', [''], "Topics to record; [''] (empty) records every topic of the graph",
              check=_string_list),
    ParamSpec('exclude_topics', [''], 'Topics never recorded', check=_string_list),
    ParamSpec('compression', 'none', 'MCAP chunk compression', choices=tuple(COMPRESSIONS)),
    ParamSpec('chunk_size', 1024 * 1024, 'MCAP chunk size (bytes)', min=1024, max=1 << 30),
    ParamSpec('flush_interval_s', 1.0, 'Close the open chunk at least this often (s); bounds '
              'what a SIGKILL loses', min=0.0, max=3600.0),
    ParamSpec('max_bag_size_bytes', 0, 'Split the bag at this file size (0: never)',
              min=0, max=1 << 50),
    ParamSpec('max_bag_duration_s', 0.0, 'Split the bag after this long (0: never)',
              min=0.0, max=1e7),
    # 10000: 2 s of a 5 kHz topic, which rides out scheduling stalls
    ParamSpec('subscription_depth', 10000, 'History depth of the recording subscriptions',
              min=1, max=100000),
    ParamSpec('max_queue', 200000, 'Messages buffered for the writer before drops',
              min=100, max=10_000_000),
    ParamSpec('discovery_period_s', 0.5, 'How often new topics are looked for (s)',
              min=0.05, max=60.0),
    ParamSpec('can_log', False, 'Also write the CAN trace to can.log (candump format)'),
    ParamSpec('can_interface', '', 'python-can interface for the trace (empty: '
              'ECO_CAN_INTERFACE or the machine default)'),
    ParamSpec('can_channel', '', 'python-can channel for the trace (empty: default)'),
    ParamSpec('card_file', '', 'Resolved test card (card.yaml) stored in the bag',
              check=_existing_file_or_empty),
    ParamSpec('parameters_file', '', 'YAML of the other nodes\' resolved parameters, stored '
              'in the bag', check=_existing_file_or_empty),
]


# Longest the recorder's shutdown may take (drain, footer, metadata.yaml) before it exits.
SHUTDOWN_TIMEOUT_S = 30.0


def default_output_dir() -> str:
    stamp = dt.datetime.now(dt.UTC).strftime('%Y%m%dT%H%M%SZ')
    return str(Path('runs') / f'{stamp}-recording')


def adapted_qos(offers: list, depth: int) -> QoSProfile:
    """Request QoS compatible with every publisher, keeping as much as they all offer."""
    reliable = bool(offers) and all(
        o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(
        o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class EvalRecorderNode(Node):
    def __init__(self):
        super().__init__('eval_recorder')
        self.cfg = declare_all(self, PARAMS)
        self.include = {t for t in self.cfg['topics'] if t}
        self.exclude = {t for t in self.cfg['exclude_topics'] if t}
        out = Path(self.cfg['output_dir'] or default_output_dir())
        self._sim_time = self.get_parameter('use_sim_time').value
        try:
            options = BagOptions(
                compression=self.cfg['compression'], chunk_size=self.cfg['chunk_size'],
                max_bag_size_bytes=self.cfg['max_bag_size_bytes'],
                max_bag_duration_s=self.cfg['max_bag_duration_s'],
                flush_interval_s=self.cfg['flush_interval_s'])
            metadata, attachments, custom = self._run_context()
            bag = BagWriter(out, options, metadata, attachments, custom)
        except (BagError, OSError, yaml.YAMLError) as err:
            raise ParameterError(f'cannot start recording in {out}: {err}') from err
        self.output_dir = out
        self.exit_code = 0
        self._failure_reported = False
        self.recording = RecordingThread(bag, self.cfg['max_queue'])
        self._subs: dict[str, object] = {}
        self._drains: dict[str, object] = {}  # topic -> take what waits on its subscription
        self._single_publisher: dict[str, bool] = {}
        self._skipped: set[str] = set()
        self.can_trace = None
        if self.cfg['can_log']:
            self.can_trace = self._start_can_trace(out)
        self._discover()
        # Housekeeping runs on wall time: under use_sim_time a ROS-clock timer would stop
        # (and discovery with it) whenever /clock does, e.g. before a replay starts.
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.cfg['discovery_period_s'], self._discover, clock=wall)
        self.create_timer(5.0, self._report, clock=wall)
        self.create_timer(0.5, self._check_failure, clock=wall)
        self.get_logger().info(f'recording to {out} (topics: '
                               f'{", ".join(sorted(self.include)) or "all"})')

    # -- run context stored with the bag ---------------------------------------------
    def _run_context(self):
        metadata: dict[str, dict[str, str]] = {}
        attachments: list[tuple[str, str, bytes]] = []
        custom: dict[str, str] = {}
        own = {name: self.get_parameter(name).value
               for name in sorted(self._parameters) if name != 'use_sim_time'}
        own['use_sim_time'] = self._sim_time
        parameters = {self.get_fully_qualified_name(): {'ros__parameters': own}}
        card_file = self.cfg['card_file']
        if card_file:
            text = Path(card_file).read_text()
            card = yaml.safe_load(text) or {}
            if not isinstance(card, dict):
                raise BagError(f'card {card_file} is not a YAML mapping')
            attachments.append(('card.yaml', 'application/yaml', text.encode()))
            run = card.get('run') if isinstance(card.get('run'), dict) else {}
            run_kind = str(run.get('kind') or card.get('run_kind') or '')
            metadata['eco_card'] = {'yaml': text, 'file': os.path.abspath(card_file),
                                    'name': str(card.get('name', Path(card_file).stem)),
                                    'run_kind': run_kind}
            custom['eco_card'] = metadata['eco_card']['name']
            if run_kind:
                custom['run_kind'] = run_kind
        params_file = self.cfg['parameters_file']
        if params_file:
            text = Path(params_file).read_text()
            loaded = yaml.safe_load(text) or {}
            if isinstance(loaded, dict):
                parameters.update(loaded)
            attachments.append(('parameters.yaml', 'application/yaml', text.encode()))
        metadata['eco_parameters'] = {'yaml': yaml.safe_dump(parameters, sort_keys=True)}
        return metadata, attachments, custom

    def _start_can_trace(self, out: Path):
        from dbw_can_bridge.transport import TransportError, resolve_transport

        from eval_recorder.can_trace import CanTrace
        try:
            transport = resolve_transport(self.cfg['can_interface'], self.cfg['can_channel'])
            trace = CanTrace(transport, out / 'can.log')
        except (TransportError, OSError) as err:
            raise ParameterError(f'can_log: {err}') from err
        self.get_logger().info(f'CAN trace {transport.describe()} -> {out / "can.log"}')
        return trace

    # -- discovery and subscriptions --------------------------------------------------
    def _wanted(self, topic: str) -> bool:
        if topic in self.exclude:
            return False
        if any(part.startswith('_') for part in topic.split('/')):
            return False  # hidden topics (e.g. action internals), as `ros2 bag record -a`
        return topic in self.include if self.include else True

    def _discover(self):
        for topic in self._subs:
            # transport gaps are only meaningful while a topic has a single publisher
            single = self.count_publishers(topic) == 1
            if not single and self._single_publisher.get(topic):
                self.recording.stats.gaps[topic].resync()
            self._single_publisher[topic] = single
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self._wanted(topic):
                continue
            offers = self.get_publishers_info_by_topic(topic)
            if not offers:
                continue  # no publisher yet: its QoS offer is unknown
            type_name = types[0]
            try:
                msg_type = message_class(type_name)
                definition = message_definition(type_name)
            except DefinitionError as err:
                self._skipped.add(topic)
                self.get_logger().error(f'not recording {topic}: {err}')
                continue
            profiles = [o.qos_profile for o in offers]
            info = TopicInfo(topic, definition.type_name,
                             tuple(profile_to_dict(p) for p in profiles),
                             definition.type_hash)
            self.recording.add_topic(info)
            qos = adapted_qos(profiles, self.cfg['subscription_depth'])
            self._subs[topic] = self._subscribe(topic, msg_type, qos)
            self.get_logger().info(f'recording {topic} [{definition.type_name}]')

    def _subscribe(self, topic: str, msg_type, qos: QoSProfile):
        push = self.recording.push
        sim_time = self._sim_time
        clock = self.get_clock()
        holder = {}
        gaps = self.recording.stats.gaps.setdefault(topic, SequenceGaps())
        single = self._single_publisher
        single[topic] = self.count_publishers(topic) == 1

        def stamp(info) -> tuple[int, int]:
            if single[topic]:
                gaps.observe(info.get('publication_sequence_number'))
            received = clock.now().nanoseconds if sim_time else (
                info.get('received_timestamp') or time.time_ns())
            return received, info.get('source_timestamp') or received

        def drain():
            """Take everything already waiting on the subscription."""
            sub = holder['sub']
            with sub.handle:
                while True:
                    taken = sub.handle.take_message(msg_type, True)
                    if taken is None:
                        break
                    received, source = stamp(taken[1])
                    push(topic, taken[0], received, source)

        def on_message(data: bytes, info: dict):
            received, source = stamp(info)
            push(topic, data, received, source)
            drain()  # one executor wake-up per burst, not per message

        holder['sub'] = self.create_subscription(msg_type, topic, on_message, qos, raw=True)
        self._drains[topic] = drain
        return holder['sub']

    def _report(self):
        s = self.recording.stats
        self.get_logger().info(
            f'{len(self._subs)} topics, received {s.received}, written {s.written}, '
            f'dropped {s.dropped_total}, max queue {s.max_queue}, '
            f'transport gaps {s.transport_gaps}'
            + (f', CAN frames {self.can_trace.frames}' if self.can_trace else '')
            + (f', write errors {s.write_errors} ({s.last_error})' if s.write_errors else ''))

    def _check_failure(self):
        failure = self.recording.failure
        if failure and not self._failure_reported:
            self._failure_reported = True
            self.exit_code = WRITE_FAILED_EXIT
            self.get_logger().error(f'recording failed: {failure}; messages are dropped from '
                                    f'now on (recover the bag: eco-bag recover '
                                    f'{self.output_dir})')

    def close(self):
        """Finish the bag (called by run_node on SIGINT/SIGTERM or shutdown)."""
        try:
            # what DDS has delivered but the executor has not handed over yet is the
            # recording's too: a publisher that saw every sample acknowledged, then the
            # SIGINT, must find them all in the bag
            for topic, drain in list(self._drains.items()):
                try:
                    drain()
                except Exception as err:  # noqa: BLE001 - the bag must still be finished
                    self.get_logger().warning(f'{topic}: not drained at shutdown: {err}')
            self._drains.clear()
            for sub in list(self._subs.values()):
                self.destroy_subscription(sub)
            self._subs.clear()
            if self.can_trace is not None:
                self.can_trace.close()
        finally:
            self.recording.close()  # the bag is finished even if the trace fails to close
        s = self.recording.stats
        if s.failure:
            self.exit_code = WRITE_FAILED_EXIT
        text = (f'[eval_recorder] closed {self.output_dir}: written {s.written}, '
                f'dropped {s.dropped_total}, files {self.recording.bag.files}'
                + (f'; FAILED: {s.failure}' if s.failure else ''))
        try:
            print(text, flush=True)
        except OSError:
            pass  # stdout on the full disk


DDS_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def use_recorder_dds_profile(env=os.environ) -> str | None:
    """Point Fast DDS at config/fastdds_recorder.xml (deep receive queues) for this process.

    Only when the RMW is Fast DDS, no profile is named already, and ECO_RECORDER_DDS_PROFILE
    is not 'off'. Must run before rclpy.init.
    """
    if env.get('ECO_RECORDER_DDS_PROFILE', '') == 'off':
        return None
    if env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp':
        return None
    if any(env.get(name) for name in DDS_PROFILE_VARS):
        return None
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        path = Path(get_package_share_directory('eval_recorder')) / 'config' / 'fastdds_recorder.xml'
    except PackageNotFoundError:
        return None
    if not path.is_file():
        return None
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(path)
    return str(path)


def main(args=None):
    use_recorder_dds_profile()
    return run_node(lambda: EvalRecorderNode(), args, shutdown_timeout_s=SHUTDOWN_TIMEOUT_S)


if __name__ == '__main__':
    raise SystemExit(main())
