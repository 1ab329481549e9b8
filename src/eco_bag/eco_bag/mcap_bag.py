"""rosbag2-compatible MCAP bag writer (ROS-free apart from the installed .msg files).

What makes the files acceptable to Jazzy's `ros2 bag info/play`, Foxglove and rosbags:
- header profile 'ros2'; one schema per type, encoding 'ros2msg', named pkg/msg/Type,
  holding the concatenated definition text; message encoding 'cdr';
- channel metadata 'offered_qos_profiles' (Jazzy's YAML) and 'topic_type_hash' (RIHS01);
- a 'rosbag2' metadata record with 'serialized_metadata' (version 9) and 'ROS_DISTRO'
  at the end of each file: without it rosbag2 parses the QoS strings as version 8;
- a metadata.yaml (version 9) beside the files, replaced atomically (temp file +
  os.replace) so a reader never sees half a file. While recording it stays true: it lists
  the closed files and the open one with the messages of its complete chunks (what a
  SIGKILL cannot take away), rewritten at most once per `metadata_interval_s`.

Durability: the mcap Writer writes to a sink that hands every write straight to the
kernel (no user-space buffer), and a chunk is written only when it is closed. A SIGKILL
therefore loses at most the open chunk; `flush_interval_s` bounds how old that can be.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from eco_common.files import atomic_write_text
from mcap.writer import CompressionType, IndexType, Writer

from eco_bag import qos_yaml
from eco_bag.msg_definitions import message_definition

PROFILE = 'ros2'
LIBRARY = 'eco_bag/0.1.0 (mcap python writer)'
ROS_DISTRO = 'jazzy'
METADATA_FILE = 'metadata.yaml'
COMPRESSIONS = {'none': CompressionType.NONE, 'lz4': CompressionType.LZ4,
                'zstd': CompressionType.ZSTD}


class BagError(RuntimeError):
    """The bag cannot be written as configured; the message says why."""


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type_name: str                      # 'pkg/msg/Type'
    offered_qos: tuple[dict, ...] = ()  # Jazzy offered_qos_profiles entries
    type_hash: str = ''                 # RIHS01_...; looked up from the .json when empty


@dataclass(frozen=True)
class BagOptions:
    base_name: str = 'run'
    compression: str = 'none'
    chunk_size: int = 1024 * 1024
    max_bag_size_bytes: int = 0          # 0: never split by size
    max_bag_duration_s: float = 0.0      # 0: never split by duration
    flush_interval_s: float = 1.0        # close the open chunk at least this often (0: only by size)
    metadata_interval_s: float = 1.0     # rewrite metadata.yaml at most this often while recording

    def __post_init__(self):
        if self.compression not in COMPRESSIONS:
            raise BagError(f'compression {self.compression!r} is not one of '
                           f'{", ".join(COMPRESSIONS)}')
        if self.chunk_size < 1024:
            raise BagError(f'chunk_size {self.chunk_size} is below 1024 bytes')


@dataclass
class FileStats:
    path: str
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    topic_counts: dict[str, int] = field(default_factory=dict)

    def copy(self) -> FileStats:
        return FileStats(self.path, self.message_count, self.start_ns, self.end_ns,
                         dict(self.topic_counts))

    def add(self, topic: str, log_time: int):
        self.message_count += 1
        self.topic_counts[topic] = self.topic_counts.get(topic, 0) + 1
        self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
        self.end_ns = log_time if self.end_ns is None else max(self.end_ns, log_time)


class _KernelSink:
    """A write/tell stream with no user-space buffer: every write reaches the kernel."""

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self):
        pass

    def close(self, sync: bool = True):
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            try:
                if sync:
                    os.fsync(fd)
            finally:
                os.close(fd)


def _yaml_dump(doc) -> str:
    dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
    return yaml.dump(doc, Dumper=dumper, sort_keys=False)


def _duration(ns: int) -> dict:
    return {'nanoseconds': int(ns)}


def _start(ns: int) -> dict:
    return {'nanoseconds_since_epoch': int(ns)}


class BagWriter:
    """Writes a rosbag2-style directory: <base>.mcap, <base>_1.mcap, ... and metadata.yaml."""

    def __init__(self, directory: str | Path, options: BagOptions | None = None,
                 file_metadata: dict[str, dict[str, str]] | None = None,
                 attachments: list[tuple[str, str, bytes]] | None = None,
                 custom_data: dict[str, str] | None = None, clock=time.time_ns):
        self.directory = Path(directory)
        self.options = options or BagOptions()
        self._file_metadata = dict(file_metadata or {})
        self._attachments = list(attachments or [])
        self._custom_data = dict(custom_data or {})
        self._clock = clock
        self._topics: dict[str, TopicInfo] = {}
        self._channel_ids: dict[str, int] = {}
        self._sequences: dict[str, int] = {}
        self._closed_files: list[FileStats] = []
        self._writer: Writer | None = None
        self._sink: _KernelSink | None = None
        self._current: FileStats | None = None
        self._file_started_ns: int | None = None
        self._last_flush = time.monotonic()
        self._durable: FileStats | None = None  # the open file's messages in written chunks
        self._durable_written: FileStats | None = None
        self._last_metadata = 0.0
        self._closed = False
        self.directory.mkdir(parents=True, exist_ok=True)
        self._open_file()
        self._write_metadata_yaml()

    # -- public API -------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, TopicInfo]:
        return dict(self._topics)

    @property
    def files(self) -> list[str]:
        names = [f.path for f in self._closed_files]
        if self._current is not None:
            names.append(self._current.path)
        return names

    @property
    def message_count(self) -> int:
        current = self._current.message_count if self._current else 0
        return current + sum(f.message_count for f in self._closed_files)

    def add_topic(self, info: TopicInfo) -> None:
        """Declare a topic (schema + channel). Unknown types raise DefinitionError."""
        if info.name in self._topics:
            return
        definition = message_definition(info.type_name)
        info = TopicInfo(info.name, definition.type_name, tuple(info.offered_qos),
                         info.type_hash or definition.type_hash)
        self._topics[info.name] = info
        self._sequences[info.name] = 0
        self._register_channel(info)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Metadata stored in this and every later file of the bag."""
        self._file_metadata[name] = dict(data)
        self._writer.add_metadata(name, dict(data))

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if self._closed:
            raise BagError('bag is closed')
        if topic not in self._channel_ids:
            raise BagError(f'topic {topic!r} was not added before its first message')
        if self._split_due(log_time_ns):
            self._rotate()
        self._sequences[topic] += 1
        before = self._sink.tell()
        self._writer.add_message(self._channel_ids[topic], log_time_ns, data,
                                 publish_time_ns, self._sequences[topic] & 0xFFFFFFFF)
        if self._file_started_ns is None:
            self._file_started_ns = log_time_ns
        self._current.add(topic, log_time_ns)
        if self._sink.tell() != before:  # a chunk (ending with this message) was written
            self._durable = self._current.copy()

    @property
    def durable_message_count(self) -> int:
        """Messages a SIGKILL now would not lose: closed files and complete chunks."""
        current = self._durable.message_count if self._durable else 0
        return current + sum(f.message_count for f in self._closed_files)

    def flush_if_due(self) -> bool:
        """Close the open chunk when it is older than flush_interval_s; True if done.

        Also brings metadata.yaml up to date with the complete chunks (at most once per
        metadata_interval_s).
        """
        if self._closed:
            return False
        interval = self.options.flush_interval_s
        now = time.monotonic()
        flushed = False
        if interval > 0 and now - self._last_flush >= interval:
            self._writer.flush()
            self._durable = self._current.copy()
            self._last_flush = now
            flushed = True
        if self._durable is not self._durable_written and \
                now - self._last_metadata >= self.options.metadata_interval_s:
            self._write_metadata_yaml(sync=False)
        return flushed

    def close(self) -> None:
        if self._closed:
            return
        self._close_file()
        self._closed = True
        self._write_metadata_yaml()

    def abandon(self) -> None:
        """After a write failure: release the file as it is (`eco-bag recover` repairs it)."""
        self._closed = True
        if self._sink is not None:
            try:
                self._sink.close(sync=False)
            except OSError:
                pass

    # -- files ------------------------------------------------------------------------
    def _file_name(self, index: int) -> str:
        base = self.options.base_name
        return f'{base}.mcap' if index == 0 else f'{base}_{index}.mcap'

    def _open_file(self):
        name = self._file_name(len(self._closed_files))
        self._sink = _KernelSink(self.directory / name)
        self._writer = Writer(self._sink, chunk_size=self.options.chunk_size,
                              compression=COMPRESSIONS[self.options.compression],
                              index_types=IndexType.ALL, repeat_channels=True,
                              repeat_schemas=True, use_chunking=True, use_statistics=True,
                              use_summary_offsets=True, enable_crcs=True)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._current = FileStats(name)
        self._durable = None
        self._file_started_ns = None
        self._schema_ids: dict[str, int] = {}
        self._channel_ids = {}
        now = self._clock()
        for att_name, media_type, payload in self._attachments:
            self._writer.add_attachment(now, now, att_name, media_type, payload)
        for meta_name, data in self._file_metadata.items():
            self._writer.add_metadata(meta_name, data)
        for info in self._topics.values():
            self._register_channel(info)
        self._last_flush = time.monotonic()

    def _register_channel(self, info: TopicInfo):
        if info.type_name not in self._schema_ids:
            definition = message_definition(info.type_name)
            self._schema_ids[info.type_name] = self._writer.register_schema(
                definition.type_name, definition.encoding, definition.text.encode())
        metadata = {'offered_qos_profiles': qos_yaml.dump_profiles(list(info.offered_qos)),
                    'topic_type_hash': info.type_hash}
        self._channel_ids[info.name] = self._writer.register_channel(
            info.name, 'cdr', self._schema_ids[info.type_name], metadata)

    def _close_file(self):
        stats = self._current
        self._writer.add_metadata('rosbag2', rosbag2_record(
            list(self._topics.values()), stats, self._custom_data))
        self._writer.finish()
        self._sink.close(sync=True)
        self._closed_files.append(stats)
        self._current = None
        self._durable = None

    def _rotate(self):
        self._close_file()
        self._write_metadata_yaml()
        self._open_file()

    def _split_due(self, log_time_ns: int) -> bool:
        if self._current.message_count == 0:
            return False
        max_size = self.options.max_bag_size_bytes
        if max_size > 0 and self._sink.tell() >= max_size:
            return True
        max_dur = self.options.max_bag_duration_s
        return (max_dur > 0 and self._file_started_ns is not None
                and log_time_ns - self._file_started_ns >= max_dur * 1e9)

    # -- metadata ---------------------------------------------------------------------
    def _write_metadata_yaml(self, sync: bool = True):
        files = list(self._closed_files)
        if self._current is not None:
            # the open file, with what its complete chunks hold (0 messages before the first)
            files.append(self._durable.copy() if self._durable else FileStats(self._current.path))
        self._durable_written = self._durable
        self._last_metadata = time.monotonic()
        write_metadata_yaml(self.directory, list(self._topics.values()), files,
                            self._custom_data, sync)


def bag_metadata(topics: list[TopicInfo], files: list[FileStats],
                 custom_data: dict[str, str] | None = None) -> dict:
    """rosbag2's bag information (metadata.yaml / the 'rosbag2' record), version 9."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    end = max(ends) if ends else start
    counts: dict[str, int] = {}
    for f in files:
        for topic, n in f.topic_counts.items():
            counts[topic] = counts.get(topic, 0) + n
    return {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': _duration(end - start),
        'starting_time': _start(start),
        'message_count': sum(f.message_count for f in files),
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': info.name,
                'type': info.type_name,
                'serialization_format': 'cdr',
                'offered_qos_profiles': [dict(p) for p in info.offered_qos],
                'type_description_hash': info.type_hash,
            },
            'message_count': counts.get(info.name, 0),
        } for info in topics],
        # rosbag2's own (file-level) compression is not used: MCAP chunks are compressed.
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': [{
            'path': f.path,
            'starting_time': _start(f.start_ns or 0),
            'duration': _duration((f.end_ns or 0) - (f.start_ns or 0)),
            'message_count': f.message_count,
        } for f in files],
        'custom_data': dict(custom_data or {}) or None,
        'ros_distro': ROS_DISTRO,
    }


def rosbag2_record(topics: list[TopicInfo], stats: FileStats,
                   custom_data: dict[str, str] | None = None) -> dict[str, str]:
    """The 'rosbag2' metadata record that ends each file (rosbag2 reads the QoS version)."""
    return {'serialized_metadata': _yaml_dump(bag_metadata(topics, [stats], custom_data)),
            'ROS_DISTRO': ROS_DISTRO}


def write_metadata_yaml(directory: Path, topics: list[TopicInfo], files: list[FileStats],
                        custom_data: dict[str, str] | None = None, sync: bool = True) -> None:
    doc = {'rosbag2_bagfile_information': bag_metadata(topics, files, custom_data)}
    atomic_write_text(Path(directory) / METADATA_FILE, _yaml_dump(doc), sync)
