"""Load a recorded run: executed trajectory, plans, SPaT observations, card, statistics.

Accepts a run directory (metadata.yaml and/or *.mcap) or one .mcap file. Every failure
is a RunLoadError that says what is wrong with which file: not an MCAP file, not a ros2
bag, truncated (recorder killed: no summary), missing topics. A truncated file can still
be read linearly with `allow_truncated=True`; the report then says so.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from eco_common.spat_codec import SpatDocument, SpatError, decode
from eco_common.time_util import to_sec
from eco_common.trajectory import Trajectory
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rclpy.serialization import deserialize_message

from eco_common import topics as T
from eval_recorder import fast_cdr
from eval_recorder.msg_definitions import DefinitionError, message_class

MCAP_MAGIC = b'\x89MCAP0\r\n'


class RunLoadError(RuntimeError):
    """A run cannot be loaded; the message names the file and the problem."""


@dataclass(frozen=True)
class RawMessage:
    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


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

    @property
    def run_kind_from_card(self) -> str:
        card = self.card or {}
        run = card.get('run') if isinstance(card.get('run'), dict) else {}
        kind = run.get('kind') or card.get('run_kind') or ''
        return str(kind)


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
    for extra in sorted(path.glob('*.mcap')):
        if extra not in files:
            files.append(extra)
    if not files:
        raise RunLoadError(f'{path}: no .mcap file (is this a run directory?)')
    return files


def _check_header(path: Path):
    with open(path, 'rb') as handle:
        head = handle.read(8)
    if head != MCAP_MAGIC:
        raise RunLoadError(f'{path}: not an MCAP file (starts with {head[:8]!r}, expected the '
                           'MCAP magic)')


def read_raw(path: Path, allow_truncated: bool = False) -> tuple[list[RawMessage], dict, bool]:
    """All messages of one file in log-time order, its metadata records, truncated flag."""
    _check_header(path)
    with open(path, 'rb') as handle:
        try:
            reader = make_reader(handle)
            header = reader.get_header()
        except McapError as err:
            raise RunLoadError(f'{path}: unreadable MCAP header ({err})') from None
        if header.profile != 'ros2':
            raise RunLoadError(f'{path}: MCAP profile {header.profile!r}, not a ros2 bag')
        try:
            summary = reader.get_summary()
        except (McapError, ValueError, EOFError) as err:
            summary = None
            reason = str(err)
        else:
            reason = 'no summary section'
        if summary is not None and summary.statistics is not None:
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            messages = []
            # file order + one stable sort is much cheaper than the reader's merge heap
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                messages.append(_raw(schema, channel, message))
            messages.sort(key=lambda m: m.log_time_ns)
            return messages, metadata, False
    if not allow_truncated:
        raise RunLoadError(truncated_message(path, reason))
    return _read_linear(path) + (True,)


def truncated_message(path: Path, reason: str) -> str:
    """What to do about a file the recorder did not finish: the one command to run."""
    return (f'{path}: truncated MCAP ({reason}): the recorder did not finish the file '
            f'(killed, or the disk filled up). Run `eco-bag recover {Path(path).parent}` '
            'to rewrite it as an indexed file (the original is kept), or pass '
            '--allow-truncated to evaluate the complete chunks as they are.')


def _raw(schema, channel, message: Message) -> RawMessage:
    return RawMessage(channel.topic, schema.name if schema else '', message.log_time,
                      message.publish_time, bytes(message.data))


def _read_linear(path: Path) -> tuple[list[RawMessage], dict]:
    """Read record by record until the file ends or breaks (what a killed recorder leaves)."""
    from mcap.records import Channel, Metadata, Schema

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[RawMessage] = []
    metadata: dict[str, dict[str, str]] = {}
    with open(path, 'rb') as handle:
        stream = StreamReader(handle, emit_chunks=False)
        try:
            for record in stream.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Message) and record.channel_id in channels:
                    channel = channels[record.channel_id]
                    messages.append(_raw(schemas.get(channel.schema_id), channel, record))
        except (McapError, EOFError, ValueError):
            pass  # the torn tail: everything before it has been read
    messages.sort(key=lambda m: m.log_time_ns)
    return messages, metadata


_TYPE_CACHE: dict[str, object] = {}


def _typed(msg: RawMessage, expected: str, read):
    if msg.type_name != expected:
        raise RunLoadError(f'topic {msg.topic} has type {msg.type_name}, expected {expected}')
    try:
        return read(msg.data)
    except fast_cdr.CdrError as err:
        raise RunLoadError(f'topic {msg.topic}: undecodable message at log time '
                           f'{msg.log_time_ns} ns: {err}') from None


def _deserialize(msg: RawMessage):
    cls = _TYPE_CACHE.get(msg.type_name)
    if cls is None:
        try:
            cls = message_class(msg.type_name)
        except DefinitionError as err:
            raise RunLoadError(f'topic {msg.topic}: {err}') from None
        _TYPE_CACHE[msg.type_name] = cls
    return deserialize_message(msg.data, cls)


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
                spat.append((m.log_time_ns * 1e-9, decode(_deserialize(m).data)))
            except SpatError:
                spat_rejected += 1
        elif m.topic == T.PLANNING_STATUS:
            arr = _deserialize(m)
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
    return RunData(source, files, executed, plans, spat, spat_rejected, plans_rejected, card,
                   metadata, counts, status, truncated, notes)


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
