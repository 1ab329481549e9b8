"""Read rosbag2 MCAP files (ROS-free), and load a recorded run from them.

The one reader of the bench's bags: every tool that opens an MCAP file goes through here.
- `bag_files`, `resolve_files`: the files of a run directory (or one .mcap file);
- `read_summary`, `is_complete`: header, summary and statistics of a file, and the one
  completeness check (a footer and a summary with statistics: what seeking readers need);
- `read_raw`: every message of a file (raw CDR), in log-time order, with its schema;
- `decode`: a message as an object with the message's fields, decoded from the schema
  stored in the bag (mcap-ros2-support's decoder; no rclpy), bit for bit the values
  rclpy's deserializer gives (tested);
- `channel_offers`: the QoS each topic's publishers offered, as recorded;
- `load_run`: a recorded run: executed trajectory, plans, SPaT observations, card, statistics.

Accepts a run directory (metadata.yaml and/or *.mcap) or one .mcap file. Every failure
is a RunLoadError that says what is wrong with which file: not an MCAP file, not a ros2
bag, truncated (recorder killed: no summary), missing topics. A truncated file can still
be read linearly with `allow_truncated=True`; the report then says so.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from eco_common.lead import LeadError, LeadPrediction, msg_to_lead
from eco_common.signal_truth import SignalRecord, TruthError
from eco_common.signal_truth import decode as truth_decode
from eco_common.spat_codec import SpatDocument, SpatError
from eco_common.spat_codec import decode as decode_spat
from eco_common.time_util import to_sec
from eco_common.trajectory import Trajectory
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from eco_bag import fast_cdr, qos_yaml
from eco_bag.msg_definitions import DefinitionError, message_definition
from eco_common import topic_names as T

MCAP_MAGIC = b'\x89MCAP0\r\n'
# What a torn or damaged file raises somewhere in the mcap reader.
_READ_ERRORS = (McapError, ValueError, EOFError, struct.error)


class RunLoadError(RuntimeError):
    """A run cannot be loaded; the message names the file and the problem."""


@dataclass(frozen=True)
class RawMessage:
    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    # the schema record stored with the message (its ros2msg definition), for `decode`
    schema: Schema | None = field(default=None, repr=False, compare=False)


@dataclass
class Series:
    """Executed trajectory samples (ROS time of the measurement)."""
    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    a: np.ndarray

    def __len__(self):
        return len(self.t)

    def as_trajectory(self, stamp: float | None = None) -> Trajectory:
        return Trajectory.from_arrays(self.t, self.s, self.v, self.a,
                                      float(self.t[0]) if stamp is None else stamp, 'executed')


@dataclass
class RunData:
    source: str
    files: list[str]
    executed: Series | None
    plans: list[Trajectory]
    spat: list[tuple[float, SpatDocument]]     # (receive time, document)
    spat_rejected: int
    plans_rejected: int
    card: dict | None
    metadata: dict[str, dict[str, str]]
    topic_counts: dict[str, int]
    planning_status: list[tuple[float, dict[str, str]]]
    truncated: bool = False
    notes: list[str] = field(default_factory=list)
    # the signal as it ran (state, start), where the source is actuated (SUMO): the
    # ground truth of the judge and of J^B (eco_common.signal_truth); empty for a plan
    signal_truth: list[tuple[str, float]] = field(default_factory=list)
    # and when cross traffic reached the major road's detectors (SUMO)
    detector_actuations: list[float] = field(default_factory=list)
    # the vehicle ahead: every /perception/lead report at receive time (None: free road)
    lead: list[tuple[float, LeadPrediction | None]] = field(default_factory=list)
    lead_rejected: int = 0

    @property
    def run_kind_from_card(self) -> str:
        card = self.card or {}
        run = card.get('run') if isinstance(card.get('run'), dict) else {}
        kind = run.get('kind') or card.get('run_kind') or ''
        return str(kind)


# -- files --------------------------------------------------------------------------------
def bag_files(run_dir: Path) -> list[Path]:
    """The bag's .mcap files in split order (run.mcap, run_1.mcap, ...)."""
    def order(p: Path):
        stem = p.stem
        tail = stem.rsplit('_', 1)[-1]
        return (stem.rsplit('_', 1)[0] if tail.isdigit() else stem,
                int(tail) if tail.isdigit() else 0)
    return sorted(Path(run_dir).glob('*.mcap'), key=order)


def resolve_files(path: str | Path) -> list[Path]:
    path = Path(path)
    if not path.exists():
        raise RunLoadError(f'{path}: no such file or directory')
    if path.is_file():
        return [path]
    meta = path / 'metadata.yaml'
    files: list[Path] = []
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
            files = [path / Path(p).name for p in info.get('relative_file_paths', [])]
        except (yaml.YAMLError, KeyError, TypeError) as err:
            raise RunLoadError(f'{meta}: not a rosbag2 metadata file ({err})') from None
    # metadata.yaml lists closed files only; a file still open (or killed) is added too.
    for extra in bag_files(path):
        if extra not in files:
            files.append(extra)
    if not files:
        raise RunLoadError(f'{path}: no .mcap file (is this a run directory?)')
    return files


# -- one file -----------------------------------------------------------------------------
def _check_header(path: Path):
    with open(path, 'rb') as handle:
        head = handle.read(8)
    if head != MCAP_MAGIC:
        raise RunLoadError(f'{path}: not an MCAP file (starts with {head[:8]!r}, expected the '
                           'MCAP magic)')


def _open(path: Path, handle):
    """(reader, header) of an open file; RunLoadError when it is not an MCAP file."""
    _check_header(path)
    try:
        reader = make_reader(handle)
        return reader, reader.get_header()
    except McapError as err:
        raise RunLoadError(f'{path}: unreadable MCAP header ({err})') from None


def _summary(reader):
    """(summary, '') of a complete file, else (None, why not): the one completeness check."""
    try:
        summary = reader.get_summary()
    except _READ_ERRORS as err:
        return None, str(err)
    if summary is None or summary.statistics is None:
        return None, 'no summary section'
    return summary, ''


@dataclass
class BagSummary:
    """What one file holds, from its summary (complete) or record by record (torn)."""
    path: Path
    profile: str
    complete: bool          # a footer and a summary with statistics
    reason: str             # why it is not complete ('' when it is)
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    topic_counts: dict[str, int] = field(default_factory=dict)
    channels: list[Channel] = field(default_factory=list)
    schemas: dict[int, Schema] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def read_summary(path: str | Path) -> BagSummary:
    """Header, summary and metadata records of one file; RunLoadError if it is no MCAP
    file (OSError if it cannot be opened). A torn file is walked record by record: its
    channels, schemas, metadata and the messages of its readable chunks."""
    path = Path(path)
    with open(path, 'rb') as handle:
        reader, header = _open(path, handle)
        summary, reason = _summary(reader)
        out = BagSummary(path, header.profile, summary is not None, reason)
        if summary is None:
            handle.seek(0)
            topics: dict[int, str] = {}
            for record in _linear_records(handle):
                if isinstance(record, Schema):
                    out.schemas[record.id] = record
                elif isinstance(record, Channel):
                    out.channels.append(record)
                    topics[record.id] = record.topic
                elif isinstance(record, Metadata):
                    out.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Message) and record.channel_id in topics:
                    topic, t = topics[record.channel_id], record.log_time
                    out.topic_counts[topic] = out.topic_counts.get(topic, 0) + 1
                    out.message_count += 1
                    out.start_ns = t if out.start_ns is None else min(out.start_ns, t)
                    out.end_ns = t if out.end_ns is None else max(out.end_ns, t)
            return out
        stats = summary.statistics
        out.message_count = stats.message_count
        if stats.message_count:
            out.start_ns, out.end_ns = stats.message_start_time, stats.message_end_time
        out.channels = list(summary.channels.values())
        out.schemas = dict(summary.schemas)
        for cid, ch in summary.channels.items():
            out.topic_counts[ch.topic] = out.topic_counts.get(ch.topic, 0) + \
                stats.channel_message_counts.get(cid, 0)
        out.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return out


def is_complete(path: str | Path) -> bool:
    """Has the file a footer and a readable summary (what a seeking reader needs)?"""
    try:
        with open(path, 'rb') as handle:
            return _summary(_open(Path(path), handle)[0])[0] is not None
    except (RunLoadError, OSError):
        return False


def channel_offers(path: str | Path) -> dict[str, list[dict]]:
    """The QoS offers recorded per topic (qos_yaml entries); QosYamlError names the topic."""
    out: dict[str, list[dict]] = {}
    for ch in read_summary(path).channels:
        try:
            offers = qos_yaml.load_profiles(ch.metadata.get('offered_qos_profiles', ''))
        except qos_yaml.QosYamlError as err:
            raise qos_yaml.QosYamlError(f'{path}: topic {ch.topic}: {err}') from None
        out.setdefault(ch.topic, offers)
    return out


def read_raw(path: Path, allow_truncated: bool = False, topics=None
             ) -> tuple[list[RawMessage], dict, bool]:
    """All messages of one file (or only those on `topics`) in log-time order, its
    metadata records, truncated flag."""
    wanted = None if topics is None else frozenset(topics)
    with open(path, 'rb') as handle:
        reader, header = _open(path, handle)
        if header.profile != 'ros2':
            raise RunLoadError(f'{path}: MCAP profile {header.profile!r}, not a ros2 bag')
        summary, reason = _summary(reader)
        if summary is not None:
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            messages = []
            # file order + one stable sort is much cheaper than the reader's merge heap
            for schema, channel, message in reader.iter_messages(
                    topics=None if wanted is None else list(wanted), log_time_order=False):
                messages.append(_raw(schema, channel, message))
            messages.sort(key=lambda m: m.log_time_ns)
            return messages, metadata, False
    if not allow_truncated:
        raise RunLoadError(truncated_message(path, reason))
    return _read_linear(path, wanted) + (True,)


def truncated_message(path: Path, reason: str) -> str:
    """What to do about a file the recorder did not finish: the one command to run."""
    return (f'{path}: truncated MCAP ({reason}): the recorder did not finish the file '
            f'(killed, or the disk filled up). Run `eco-bag recover {Path(path).parent}` '
            'to rewrite it as an indexed file (the original is kept), or pass '
            '--allow-truncated to evaluate the complete chunks as they are.')


def _raw(schema, channel, message: Message) -> RawMessage:
    return RawMessage(channel.topic, schema.name if schema else '', message.log_time,
                      message.publish_time, bytes(message.data), schema)


def _linear_records(handle):
    """Records of a file from the start until it ends or breaks (a killed recorder's)."""
    stream = StreamReader(handle, emit_chunks=False)
    try:
        yield from stream.records
    except _READ_ERRORS:
        return  # the torn tail: everything before it has been read


def _read_linear(path: Path, wanted=None) -> tuple[list[RawMessage], dict]:
    """Read record by record until the file ends or breaks (what a killed recorder leaves)."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[RawMessage] = []
    metadata: dict[str, dict[str, str]] = {}
    with open(path, 'rb') as handle:
        for record in _linear_records(handle):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Metadata):
                metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Message) and record.channel_id in channels:
                channel = channels[record.channel_id]
                if wanted is None or channel.topic in wanted:
                    messages.append(_raw(schemas.get(channel.schema_id), channel, record))
    messages.sort(key=lambda m: m.log_time_ns)
    return messages, metadata


# -- decoding -----------------------------------------------------------------------------
_DECODERS: dict[tuple, object] = {}


def _decoder(msg: RawMessage):
    schema = msg.schema
    if schema is None:  # a message built in memory: the installed definition of its type
        try:
            definition = message_definition(msg.type_name)
        except DefinitionError as err:
            raise RunLoadError(f'topic {msg.topic}: {err}') from None
        schema = Schema(id=0, name=definition.type_name, encoding=definition.encoding,
                        data=definition.text.encode())
    data = schema.data if isinstance(schema.data, bytes) else bytes(schema.data)
    key = (schema.name, schema.encoding, data)  # bytes cache their hash
    decoder = _DECODERS.get(key)
    if decoder is None:
        from mcap_ros2.decoder import DecoderFactory
        try:
            decoder = DecoderFactory().decoder_for('cdr', schema)
        except McapError as err:
            raise RunLoadError(f'topic {msg.topic}: schema {schema.name}: {err}') from None
        if decoder is None:
            raise RunLoadError(f'topic {msg.topic}: schema {schema.name} is encoded as '
                               f'{schema.encoding!r}, not ros2msg: cannot decode it')
        _DECODERS[key] = decoder
    return decoder


def decode(msg: RawMessage):
    """The message as an object with its fields (nested messages, lists, str, int, float),
    decoded from its stored schema; RunLoadError when it does not decode."""
    decoder = _decoder(msg)
    try:
        return decoder(msg.data)
    except (*_READ_ERRORS, IndexError, UnicodeDecodeError) as err:
        raise RunLoadError(f'topic {msg.topic}: undecodable message at log time '
                           f'{msg.log_time_ns} ns: {err}') from None


# -- a recorded run -----------------------------------------------------------------------
def _typed(msg: RawMessage, expected: str, read):
    if msg.type_name != expected:
        raise RunLoadError(f'topic {msg.topic} has type {msg.type_name}, expected {expected}')
    try:
        return read(msg.data)
    except fast_cdr.CdrError as err:
        raise RunLoadError(f'topic {msg.topic}: undecodable message at log time '
                           f'{msg.log_time_ns} ns: {err}') from None


def _plan_from_cdr(data: bytes) -> Trajectory:
    """Same result as eco_common.plan_msg.msg_to_trajectory (tested), ~50x faster."""
    stamp, names, t_rel, s, v, a = fast_cdr.joint_trajectory(data)
    if names != ['s']:
        raise ValueError(f"expected joint_names ['s'], got {names}")
    return Trajectory.from_arrays(stamp + t_rel, s, v, a, stamp, '')


def load_run(path: str | Path, allow_truncated: bool = False) -> RunData:
    files = resolve_files(path)
    raw: list[RawMessage] = []
    metadata: dict[str, dict[str, str]] = {}
    truncated = False
    for f in files:
        messages, meta, torn = read_raw(f, allow_truncated)
        raw.extend(messages)
        metadata.update(meta)
        truncated = truncated or torn
    raw.sort(key=lambda m: m.log_time_ns)
    return build_run(str(path), [str(f) for f in files], raw, metadata, truncated)


def build_run(source: str, files: list[str], raw: list[RawMessage],
              metadata: dict[str, dict[str, str]], truncated: bool = False) -> RunData:
    counts: dict[str, int] = {}
    odom_t, odom_s, odom_v = [], [], []
    accel_t, accel_a = [], []
    plans: list[Trajectory] = []
    spat: list[tuple[float, SpatDocument]] = []
    spat_rejected = plans_rejected = 0
    status: list[tuple[float, dict[str, str]]] = []
    notes: list[str] = []
    truth = SignalRecord()            # /spat/truth: the signal as it ran (SUMO)
    lead: list[tuple[float, LeadPrediction | None]] = []
    lead_rejected = 0
    truth_rejected = 0
    for m in raw:
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if m.topic == T.ODOM:
            stamp, s, v = _typed(m, 'nav_msgs/msg/Odometry', fast_cdr.odometry)
            odom_t.append(stamp or m.log_time_ns * 1e-9)  # unstamped: the receive time
            odom_s.append(s)
            odom_v.append(v)
        elif m.topic == T.ACCEL:
            stamp, a = _typed(m, 'geometry_msgs/msg/AccelStamped', fast_cdr.accel_stamped)
            accel_t.append(stamp or m.log_time_ns * 1e-9)
            accel_a.append(a)
        elif m.topic == T.TRAJECTORY:
            try:
                plans.append(_plan_from_cdr(_typed(m, 'trajectory_msgs/msg/JointTrajectory',
                                                   lambda d: d)))
            except (ValueError, IndexError) as err:
                plans_rejected += 1
                if plans_rejected == 1:
                    notes.append(f'plan rejected: {err}')
        elif m.topic == T.SPAT:
            try:
                spat.append((m.log_time_ns * 1e-9, decode_spat(decode(m).data)))
            except SpatError:
                spat_rejected += 1
        elif m.topic == T.SPAT_TRUTH:
            try:
                if not truth_decode(decode(m).data).into(truth):
                    truth_rejected += 1
            except TruthError:
                truth_rejected += 1
        elif m.topic == T.LEAD:
            try:
                lead.append((m.log_time_ns * 1e-9, msg_to_lead(decode(m))))
            except (LeadError, ValueError, IndexError) as err:
                lead_rejected += 1
                if lead_rejected == 1:
                    notes.append(f'lead report rejected: {err}')
        elif m.topic == T.PLANNING_STATUS:
            arr = decode(m)
            for st in arr.status:
                if st.name == 'planner' or st.name.endswith('planner'):
                    status.append((to_sec(arr.header.stamp),
                                   {kv.key: kv.value for kv in st.values}))
    executed = _executed_series(odom_t, odom_s, odom_v, accel_t, accel_a, notes)
    card = None
    if 'eco_card' in metadata and metadata['eco_card'].get('yaml'):
        try:
            card = yaml.safe_load(metadata['eco_card']['yaml'])
        except yaml.YAMLError as err:
            notes.append(f'stored card is not valid YAML: {err}')
    plans.sort(key=lambda p: p.stamp)
    if truth_rejected:
        notes.append(f'{truth_rejected} /spat/truth message(s) rejected (malformed, or not '
                     'following the record)')
    return RunData(source, files, executed, plans, spat, spat_rejected, plans_rejected, card,
                   metadata, counts, status, truncated, notes, truth.phases(),
                   list(truth.actuations), lead, lead_rejected)


def _executed_series(t, s, v, at, aa, notes) -> Series | None:
    if not t:
        return None
    t = np.asarray(t, float)
    order = np.argsort(t, kind='stable')
    t, s, v = t[order], np.asarray(s, float)[order], np.asarray(v, float)[order]
    keep = np.concatenate(([True], np.diff(t) > 0))  # duplicate stamps: keep the first
    if not keep.all():
        notes.append(f'{int((~keep).sum())} odometry samples with repeated stamps dropped')
    t, s, v = t[keep], s[keep], v[keep]
    finite = np.isfinite(s) & np.isfinite(v)
    t, s, v = t[finite], s[finite], v[finite]
    if len(at) >= 2:
        at = np.asarray(at, float)
        order = np.argsort(at, kind='stable')
        a = np.interp(t, at[order], np.asarray(aa, float)[order])
    elif len(t) >= 2:
        a = np.gradient(v, t)
        notes.append('no /vehicle/accel: acceleration differentiated from the speed')
    else:
        a = np.zeros_like(t)
    a = np.where(np.isfinite(a), a, 0.0)
    return Series(t, s, v, a)


def spat_revisions(spat: list[tuple[float, SpatDocument]], t_from: float = -math.inf,
                   t_to: float = math.inf) -> list[int]:
    return sorted({doc.revision for when, doc in spat if t_from <= when <= t_to})
