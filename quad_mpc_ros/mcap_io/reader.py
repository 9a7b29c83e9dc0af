# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Reading rosbag2-style MCAP logs: topics, raw messages, decoded messages; truncation-aware.

Two ways to decode a message:

- :meth:`LogReader.decode` — ROS-free, from the schema embedded in the file (``mcap_ros2``):
  attribute access like a ROS message (``m.pose.pose.position.x``); what ``quad-mpc report``
  uses, since it needs no ROS installation.
- :func:`deserialize_ros` — a native rclpy message object through ``rclpy.serialization``
  (needs the message package installed).

A file cut short (a recorder killed with SIGKILL: no summary, no footer, maybe half a chunk)
is rejected with a :class:`McapLogError` that says so and points to ``quad-mpc mcap recover``,
unless ``allow_truncated=True``, in which case every message of every complete chunk is read
(:func:`scan_records` does the robust record-by-record walk, also used by :mod:`.recover`).
"""
from __future__ import annotations

import importlib
import io
import os
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Footer,
    Header,
    McapRecord,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import breakup_chunk

from .definitions import split_type_name
from .errors import McapLogError, TruncatedLogError

MAGIC = b"\x89MCAP0\r\n"
_RECORD_PREFIX = 9  # opcode (1) + length (8)
# record classes by opcode; their static ``read`` is untyped in mcap, hence Any
_TOP_LEVEL: dict[int, Any] = {
    Opcode.HEADER: Header,
    Opcode.FOOTER: Footer,
    Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel,
    Opcode.CHUNK: Chunk,
    Opcode.METADATA: Metadata,
    Opcode.ATTACHMENT: Attachment,
}
RECOVER_HINT = "run `quad-mpc mcap recover IN OUT` to salvage the complete chunks"


@dataclass
class ScanStatus:
    """Outcome of :func:`scan_records`, filled in as the scan proceeds.

    complete: the footer and closing magic were reached.
    valid_end: byte offset just past the last record that was read whole and valid.
    file_size: size of the file in bytes.
    problem: why the scan stopped early (``""`` if it did not).
    chunks: complete chunks read.
    """

    complete: bool = False
    valid_end: int = 0
    file_size: int = 0
    problem: str = ""
    chunks: int = 0


@dataclass(frozen=True)
class TopicInfo:
    """One recorded topic (MCAP channel) and its schema."""

    topic: str
    type_name: str
    message_count: int
    qos_profiles_yaml: str
    type_hash: str
    schema_encoding: str
    definition: str
    channel_id: int


@dataclass(frozen=True)
class LogMessage:
    """One recorded message: raw CDR ``data``; times in ns since the epoch."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes
    channel_id: int


def _check_path(path: Path) -> None:
    if not path.exists():
        raise McapLogError(f"{path}: no such file")
    if not path.is_file():
        raise McapLogError(f"{path}: not a regular file")


def _check_magic(stream: io.BufferedReader, path: Path) -> None:
    magic = stream.read(len(MAGIC))
    if magic != MAGIC:
        what = "empty file" if not magic else "bad magic bytes"
        raise McapLogError(f"{path}: not an MCAP file ({what})")


def scan_records(stream: io.BufferedReader, status: ScanStatus) -> Iterator[McapRecord]:
    """Walk a seekable MCAP stream positioned at offset 0, yielding records in file order.

    Chunks are validated whole (length, decompression, CRC) before any of their records
    (schemas, channels, messages) are yielded; message indexes and summary records are
    skipped. The walk stops at the footer, or at the first incomplete or corrupt record — it
    never raises for those, but notes them in ``status``. Raises McapLogError only for a
    stream that is not MCAP at all.
    """
    stream.seek(0, os.SEEK_END)
    status.file_size = stream.tell()
    stream.seek(0)
    _check_magic(stream, Path(getattr(stream, "name", "<stream>")))
    offset = len(MAGIC)
    status.valid_end = offset
    while True:
        prefix = stream.read(_RECORD_PREFIX)
        if len(prefix) < _RECORD_PREFIX:
            status.problem = (
                f"file ends at byte {status.file_size} without a footer"
                if not prefix
                else f"truncated record header at byte {offset}"
            )
            return
        opcode, length = struct.unpack("<BQ", prefix)
        if length > status.file_size - offset - _RECORD_PREFIX:
            status.problem = f"truncated record (opcode 0x{opcode:02x}) at byte {offset}"
            return
        body = stream.read(length)
        cls = _TOP_LEVEL.get(opcode)
        records: list[McapRecord] = []
        if cls is not None:
            try:
                data = ReadDataStream(io.BytesIO(body), calculate_crc=False)
                record = cls.read(data, length) if cls is Message else cls.read(data)
                if isinstance(record, Chunk):
                    records = breakup_chunk(record, validate_crc=True)
                    status.chunks += 1
                else:
                    records = [record]
            except Exception as exc:  # corrupt record: zstd/lz4 error, CRC, bad lengths
                status.problem = f"corrupt record (opcode 0x{opcode:02x}) at byte {offset}: {exc}"
                return
        offset += _RECORD_PREFIX + length
        status.valid_end = offset
        for record in records:
            if isinstance(record, Footer):
                status.complete = stream.read(len(MAGIC)) == MAGIC
                if status.complete:
                    status.valid_end = offset + len(MAGIC)
                else:
                    start = offset - _RECORD_PREFIX - length
                    status.problem = f"footer at byte {start} not followed by the closing magic"
                return
            yield record


@dataclass
class _Index:
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start_time: int = 0
    end_time: int = 0
    message_count: int = 0
    profile: str = ""
    library: str = ""


class LogReader:
    """Read-only view of one MCAP log (see module docstring).

    ``path``: the ``.mcap`` file. ``allow_truncated``: accept a file without summary/footer
    and read its complete chunks. The constructor raises McapLogError (a ValueError) for a
    missing file or one that is not MCAP, TruncatedLogError (a McapLogError) for a file without
    summary/footer unless ``allow_truncated``, OSError when the file cannot be read.
    """

    def __init__(self, path: str | os.PathLike[str], *, allow_truncated: bool = False) -> None:
        self.path = Path(path)
        _check_path(self.path)
        self.allow_truncated = allow_truncated
        self.status = ScanStatus()
        self._decoders: dict[int, Callable[[bytes], Any]] = {}
        with open(self.path, "rb") as stream:
            _check_magic(stream, self.path)
            index = self._index_from_summary(stream)
            if index is None:
                index = self._index_from_scan(stream)
            else:
                self.status.complete = True
                self.status.file_size = self.status.valid_end = self.path.stat().st_size
        self._index = index

    # -- indexing -----------------------------------------------------------------------
    def _index_from_summary(self, stream: io.BufferedReader) -> _Index | None:
        size = self.path.stat().st_size
        if size < 2 * len(MAGIC):
            return None
        stream.seek(size - len(MAGIC))
        if stream.read(len(MAGIC)) != MAGIC:
            return None
        try:
            stream.seek(0)
            reader = SeekingReader(stream)
            header = reader.get_header()
            summary = reader.get_summary()
        except Exception:  # damaged summary/footer: fall back to the record-by-record scan
            return None
        if summary is None or summary.statistics is None:
            return None
        stats = summary.statistics
        return _Index(
            schemas=dict(summary.schemas),
            channels=dict(summary.channels),
            counts=dict(stats.channel_message_counts),
            start_time=stats.message_start_time,
            end_time=stats.message_end_time,
            message_count=stats.message_count,
            profile=header.profile,
            library=header.library,
        )

    def _index_from_scan(self, stream: io.BufferedReader) -> _Index:
        index = _Index()
        status = self.status
        for record in scan_records(stream, status):
            if isinstance(record, Header):
                index.profile, index.library = record.profile, record.library
            elif isinstance(record, Schema):
                index.schemas[record.id] = record
            elif isinstance(record, Channel):
                index.channels[record.id] = record
            elif isinstance(record, Message):
                if index.message_count == 0:
                    index.start_time = index.end_time = record.log_time
                index.start_time = min(index.start_time, record.log_time)
                index.end_time = max(index.end_time, record.log_time)
                index.message_count += 1
                index.counts[record.channel_id] = index.counts.get(record.channel_id, 0) + 1
        if not status.complete and not self.allow_truncated:
            raise TruncatedLogError(
                f"{self.path}: truncated or incomplete MCAP file ({status.problem}); "
                f"{status.chunks} complete chunk(s) with {index.message_count} message(s) "
                f"are readable: {RECOVER_HINT}"
            )
        return index

    # -- metadata -----------------------------------------------------------------------
    @property
    def complete(self) -> bool:
        """True if the file has its summary and footer (closed cleanly)."""
        return self.status.complete

    @property
    def profile(self) -> str:
        """Header profile (``ros2`` for rosbag2-convention files)."""
        return self._index.profile

    @property
    def message_count(self) -> int:
        """Messages in the file (readable ones, for a truncated file)."""
        return self._index.message_count

    @property
    def start_time(self) -> int:
        """Earliest log time, ns (0 if there are no messages)."""
        return self._index.start_time

    @property
    def end_time(self) -> int:
        """Latest log time, ns (0 if there are no messages)."""
        return self._index.end_time

    def _schema(self, channel: Channel) -> Schema | None:
        return self._index.schemas.get(channel.schema_id) if channel.schema_id else None

    def _type_name(self, channel: Channel) -> str:
        schema = self._schema(channel)
        return schema.name if schema is not None else ""

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Recorded topics by name, sorted."""
        out: dict[str, TopicInfo] = {}
        for cid, ch in sorted(self._index.channels.items(), key=lambda kv: kv[1].topic):
            schema = self._schema(ch)
            out[ch.topic] = TopicInfo(
                topic=ch.topic,
                type_name=schema.name if schema else "",
                message_count=self._index.counts.get(cid, 0),
                qos_profiles_yaml=ch.metadata.get("offered_qos_profiles", ""),
                type_hash=ch.metadata.get("topic_type_hash", ""),
                schema_encoding=schema.encoding if schema else "",
                definition=schema.data.decode("utf-8", "replace") if schema else "",
                channel_id=cid,
            )
        return out

    # -- messages -----------------------------------------------------------------------
    def messages(
        self,
        topics: Iterable[str] | None = None,
        *,
        start_ns: int | None = None,
        end_ns: int | None = None,
        log_time_order: bool = True,
    ) -> Iterator[LogMessage]:
        """Messages of ``topics`` (all if None) with ``start_ns <= log_time < end_ns``.

        ``log_time_order``: sorted by log time (ties in file order); else file order.
        Raises McapLogError when the file's data turns out corrupt while iterating, OSError
        when it can no longer be read.
        """
        wanted = None if topics is None else set(topics)
        records = self._raw_messages(wanted, log_time_order)
        for channel, msg in records:
            if wanted is not None and channel.topic not in wanted:
                continue
            if start_ns is not None and msg.log_time < start_ns:
                continue
            if end_ns is not None and msg.log_time >= end_ns:
                continue
            yield LogMessage(
                topic=channel.topic,
                type_name=self._type_name(channel),
                log_time=msg.log_time,
                publish_time=msg.publish_time,
                sequence=msg.sequence,
                data=bytes(msg.data),
                channel_id=msg.channel_id,
            )

    def _raw_messages(
        self, wanted: set[str] | None, log_time_order: bool
    ) -> Iterator[tuple[Channel, Message]]:
        with open(self.path, "rb") as stream:
            if self.status.complete and log_time_order:
                reader = SeekingReader(stream)
                try:
                    for _schema, channel, msg in reader.iter_messages(
                        topics=None if wanted is None else sorted(wanted), log_time_order=True
                    ):
                        yield channel, msg
                except (McapError, struct.error, ValueError) as exc:
                    raise McapLogError(f"{self.path}: corrupt MCAP data: {exc}") from None
                return
            channels: dict[int, Channel] = dict(self._index.channels)
            found: list[tuple[Channel, Message]] = []
            for record in scan_records(stream, ScanStatus()):
                if isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    known = channels.get(record.channel_id)
                    if known is None:
                        continue
                    if log_time_order:
                        found.append((known, record))
                    else:
                        yield known, record
            if log_time_order:
                found.sort(key=lambda cm: cm[1].log_time)  # stable: ties keep file order
                yield from found

    def decode(self, msg: LogMessage) -> Any:
        """ROS-free decode of ``msg`` from the embedded schema (``mcap_ros2``).

        Raises McapLogError (a ValueError) if the channel has no ``ros2msg`` schema or the data
        does not parse.
        """
        decoder = self._decoders.get(msg.channel_id)
        if decoder is None:
            from mcap_ros2.decoder import DecoderFactory

            channel = self._index.channels.get(msg.channel_id)
            schema = self._schema(channel) if channel else None
            try:
                decoder = DecoderFactory().decoder_for("cdr", schema)
            except Exception as exc:
                raise McapLogError(f"{msg.topic}: cannot build a decoder: {exc}") from None
            if decoder is None:
                raise McapLogError(f"{msg.topic}: no ros2msg schema to decode {msg.type_name!r}")
            self._decoders[msg.channel_id] = decoder
        try:
            return decoder(msg.data)
        except Exception as exc:
            raise McapLogError(f"{msg.topic}: cannot decode message as {msg.type_name}: {exc}") from None


def message_class(type_name: str) -> type:
    """The generated Python class of ``type_name`` (``pkg/msg/Type``); needs it installed.

    Raises TypeNameError (a ValueError) for a malformed name, McapLogError when the type is
    not installed.
    """
    package, kind, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f"{package}.{kind}")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise McapLogError(f"type {type_name!r} is not installed: {exc}") from None


def deserialize_ros(msg: LogMessage) -> Any:
    """``msg`` as a native ROS message object (rclpy deserialisation).

    Raises McapLogError (type not installed), TypeNameError (malformed type name), ImportError
    without rclpy, and whatever rclpy raises for data that does not deserialise.
    """
    from rclpy.serialization import deserialize_message

    return deserialize_message(msg.data, message_class(msg.type_name))


def open_log(path: str | os.PathLike[str], *, allow_truncated: bool = False) -> LogReader:
    """Shorthand for :class:`LogReader`; raises as its constructor."""
    return LogReader(path, allow_truncated=allow_truncated)
