"""Rewrite a truncated MCAP (a killed recorder) into a valid, indexed file (ROS-free).

What a SIGKILL or a full disk leaves: the header, the attachments and metadata written at
the start, every chunk closed before the kill, and part of the chunk being written; no
summary, no footer. Seeking readers (mcap's indexed reader, Lichtblick, rosbag2's
reader) refuse such a file; a streaming read gets the complete chunks.

`recover_file` walks the file record by record, keeps every complete record, and from
the torn last chunk salvages the records its compressed prefix decodes to (zstd and lz4
frames decode as a stream, so only the last partly written messages are lost). It then
writes a new file the way the recorder does (same schemas, channels with their QoS
metadata, attachments, metadata records, every message with its log/publish time and
sequence, chunk and message indexes, statistics, the 'rosbag2' record) and regenerates
metadata.yaml. The original is kept beside it as <name>.truncated. This is what
`mcap recover` plus `ros2 bag reindex` do for a rosbag2 directory.
"""
from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

from eco_bag import qos_yaml
from eco_bag.bag_reader import bag_files, is_complete, read_summary
from eco_bag.mcap_bag import (
    LIBRARY,
    PROFILE,
    FileStats,
    TopicInfo,
    _KernelSink,
    rosbag2_record,
    write_metadata_yaml,
)

MAGIC = b'\x89MCAP0\r\n'
OP_CHUNK = 0x06
TRUNCATED_SUFFIX = '.truncated'
_COMPRESSION_OUT = {'': CompressionType.NONE, 'lz4': CompressionType.LZ4,
                    'zstd': CompressionType.ZSTD}


class RecoverError(RuntimeError):
    """The file cannot be recovered; the message says why."""


@dataclass
class Salvage:
    """What a damaged file still holds, in file order."""
    path: Path
    profile: str = ''
    library: str = ''
    compression: str = 'zstd'
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    complete_chunks: int = 0
    partial_chunk_messages: int = 0   # salvaged from the torn chunk
    lost_bytes: int = 0               # bytes after the last record that could be used
    had_footer: bool = False


@dataclass
class RecoverResult:
    path: Path
    original: Path | None          # where the damaged file was kept (None: nothing to do)
    messages: int
    complete_chunks: int
    partial_chunk_messages: int
    lost_bytes: int

    def describe(self) -> str:
        if self.original is None:
            return f'{self.path.name}: complete (footer and summary present), left as it is'
        return (f'{self.path.name}: recovered {self.messages} messages ({self.complete_chunks} '
                f'complete chunks + {self.partial_chunk_messages} messages salvaged from the '
                f'torn one; {self.lost_bytes} bytes unusable); original kept as '
                f'{self.original.name}')


def _complete_prefix(data: bytes) -> int:
    """Offset after the last whole record (opcode u8, length u64, body)."""
    pos = len(MAGIC)
    while pos + 9 <= len(data):
        length = int.from_bytes(data[pos + 1:pos + 9], 'little')
        if pos + 9 + length > len(data):
            break
        pos += 9 + length
    return pos


def _records(stream: bytes, skip_magic: bool):
    """Complete records of `stream`, stopping quietly where it breaks."""
    reader = StreamReader(io.BytesIO(stream), skip_magic=skip_magic, emit_chunks=True)
    try:
        yield from reader.records
    except (McapError, EOFError, ValueError, struct.error):
        return


def _decompress_prefix(compression: str, data: bytes) -> bytes:
    """As much of a truncated compressed chunk as decodes (frames decode as a stream)."""
    try:
        if compression == '':
            return data
        if compression == 'zstd':
            import zstandard
            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        if compression == 'lz4':
            import lz4.frame
            return lz4.frame.LZ4FrameDecompressor().decompress(data)
    except Exception:  # noqa: BLE001 - a corrupt tail decodes to nothing, never fails recovery
        return b''
    return b''


def _torn_chunk_records(body: bytes) -> tuple[str, list]:
    """Records of a chunk whose body is cut short: (compression, records)."""
    head = struct.Struct('<QQQI')
    if len(body) < head.size + 4:
        return '', []
    pos = head.size
    (name_len,) = struct.unpack_from('<I', body, pos)
    pos += 4
    compression = body[pos:pos + name_len].decode(errors='replace')
    pos += name_len + 8  # the records' length (u64) says how long it should have been
    if pos > len(body):
        return compression, []
    raw = _decompress_prefix(compression, body[pos:])
    if not raw:
        return compression, []
    # the decoded records, as a record stream (no magic), up to the last complete one
    return compression, list(_records(raw[:_complete_prefix(MAGIC + raw) - len(MAGIC)],
                                      skip_magic=True))


def salvage(path: Path) -> Salvage:
    data = Path(path).read_bytes()
    if not data.startswith(MAGIC):
        raise RecoverError(f'{path}: not an MCAP file (starts with {data[:8]!r})')
    out = Salvage(Path(path))
    end = _complete_prefix(data)

    def take(record):
        if isinstance(record, Schema):
            out.schemas[record.id] = record
        elif isinstance(record, Channel):
            out.channels[record.id] = record
        elif isinstance(record, Message):
            out.messages.append(record)
        elif isinstance(record, Attachment):
            out.attachments.append(record)
        elif isinstance(record, Metadata):
            out.metadata.append(record)
        elif isinstance(record, Footer):
            out.had_footer = True

    for record in _records(data[:end], skip_magic=False):
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except (McapError, ValueError, struct.error):
                continue  # a chunk that does not check out is lost whole
            out.complete_chunks += 1
            out.compression = record.compression
            for item in inner:
                take(item)
        elif hasattr(record, 'profile'):  # Header
            out.profile, out.library = record.profile, record.library
        else:
            take(record)
    tail = data[end:]
    if len(tail) >= 9 and tail[0] == OP_CHUNK:
        compression, inner = _torn_chunk_records(tail[9:])
        if compression in _COMPRESSION_OUT:
            out.compression = compression
        before = len(out.messages)
        for item in inner:
            take(item)
        out.partial_chunk_messages = len(out.messages) - before
        out.lost_bytes = len(tail) if not inner else 0
    else:
        out.lost_bytes = len(tail)
    return out


def _topic_info(channel: Channel, schema: Schema | None) -> TopicInfo:
    text = channel.metadata.get('offered_qos_profiles', '')
    try:
        offered = tuple(qos_yaml.load_profiles(text)) if text else ()
    except Exception:  # noqa: BLE001 - unreadable QoS text: the topic is still recovered
        offered = ()
    return TopicInfo(channel.topic, schema.name if schema else '', offered,
                     channel.metadata.get('topic_type_hash', ''))


def _custom_data(metadata: dict[str, dict[str, str]]) -> dict[str, str]:
    """metadata.yaml custom_data from the recorder's 'eco_card' metadata record."""
    card = metadata.get('eco_card')
    if card is None:
        return {}
    custom = {'eco_card': card.get('name', '')}
    if card.get('run_kind'):
        custom['run_kind'] = card['run_kind']
    return custom


def write_recovered(found: Salvage, target: Path, name: str
                    ) -> tuple[FileStats, list[TopicInfo], dict[str, str]]:
    """A complete, indexed MCAP (to be called `name`) from the salvaged records; what
    metadata.yaml needs."""
    sink = _KernelSink(target)
    writer = Writer(sink, chunk_size=1024 * 1024,
                    compression=_COMPRESSION_OUT.get(found.compression, CompressionType.ZSTD),
                    index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
                    use_chunking=True, use_statistics=True, use_summary_offsets=True,
                    enable_crcs=True)
    writer.start(profile=found.profile or PROFILE, library=found.library or LIBRARY)
    for att in found.attachments:
        writer.add_attachment(att.create_time, att.log_time, att.name, att.media_type,
                              att.data)
    for meta in found.metadata:
        if meta.name != 'rosbag2':  # rewritten below with the recovered counts
            writer.add_metadata(meta.name, dict(meta.metadata))
    schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                  for sid, s in found.schemas.items()}
    channel_ids = {}
    topics: list[TopicInfo] = []
    for cid, ch in found.channels.items():
        if ch.schema_id and ch.schema_id not in schema_ids:
            continue  # its schema was in the lost part: its messages cannot be typed
        channel_ids[cid] = writer.register_channel(ch.topic, ch.message_encoding,
                                                   schema_ids.get(ch.schema_id, 0),
                                                   dict(ch.metadata))
        topics.append(_topic_info(ch, found.schemas.get(ch.schema_id)))
    stats = FileStats(name)
    for msg in found.messages:
        new_id = channel_ids.get(msg.channel_id)
        if new_id is None:
            continue
        writer.add_message(new_id, msg.log_time, msg.data, msg.publish_time, msg.sequence)
        stats.add(found.channels[msg.channel_id].topic, msg.log_time)
    first_records = {}
    for meta in found.metadata:
        first_records.setdefault(meta.name, dict(meta.metadata))
    custom = {**_custom_data(first_records), 'recovered': 'eco-bag recover'}
    writer.add_metadata('rosbag2', rosbag2_record(topics, stats, custom))
    writer.finish()
    sink.close(sync=True)
    return stats, topics, custom


def recover_file(path: Path) -> tuple[RecoverResult, tuple]:
    """Recover one file in place (original kept as <name>.truncated)."""
    path = Path(path)
    original = path.with_name(path.name + TRUNCATED_SUFFIX)
    found = salvage(path)
    tmp = path.with_name(f'.{path.name}.recovering')
    try:
        written = write_recovered(found, tmp, path.name)
        os.replace(path, original)
        os.replace(tmp, path)
    except OSError as err:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise RecoverError(f'{path}: cannot write the recovered file: {err.strerror}') from err
    return RecoverResult(path, original, written[0].message_count, found.complete_chunks,
                         found.partial_chunk_messages, found.lost_bytes), written


def _complete_stats(path: Path) -> tuple[FileStats, list[TopicInfo], dict[str, str]]:
    """FileStats and topics of an intact file, from its summary (for metadata.yaml)."""
    summary = read_summary(path)
    stats = FileStats(path.name, summary.message_count, summary.start_ns, summary.end_ns,
                      dict(summary.topic_counts))
    topics = [_topic_info(ch, summary.schemas.get(ch.schema_id)) for ch in summary.channels]
    return stats, topics, _custom_data(summary.metadata)


def recover_bag(target: str | Path) -> list[RecoverResult]:
    """Recover every truncated file of a run directory (or one file) and reindex.

    metadata.yaml is regenerated from what the files now hold, as `ros2 bag reindex` does.
    """
    target = Path(target)
    if not target.exists():
        raise RecoverError(f'{target}: no such file or directory')
    directory = target if target.is_dir() else target.parent
    files = bag_files(directory) if target.is_dir() else [target]
    if not files:
        raise RecoverError(f'{directory}: no .mcap file (is this a run directory?)')
    results: list[RecoverResult] = []
    all_stats: list[FileStats] = []
    topics: dict[str, TopicInfo] = {}
    custom: dict[str, str] = {}
    for path in files:
        if is_complete(path):
            stats, file_topics, file_custom = _complete_stats(path)
            results.append(RecoverResult(path, None, stats.message_count, 0, 0, 0))
        else:
            result, (stats, file_topics, file_custom) = recover_file(path)
            results.append(result)
        all_stats.append(stats)
        for info in file_topics:
            topics.setdefault(info.name, info)
        custom.update(file_custom)
    if target.is_dir():  # always: a killed recorder's metadata.yaml may be behind the files
        write_metadata_yaml(directory, list(topics.values()), all_stats, custom or None)
    return results
