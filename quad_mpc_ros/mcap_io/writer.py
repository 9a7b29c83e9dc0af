# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""rosbag2-convention MCAP writer for raw (already CDR-serialised) ROS 2 messages.

Layout, as rosbag2's MCAP storage plugin: header profile ``ros2``; one schema per type named
``pkg/msg/Type`` with encoding ``ros2msg`` and the full concatenated definition
(:mod:`.definitions`); one channel per topic with message encoding ``cdr`` and metadata
``offered_qos_profiles`` (YAML, :mod:`.qos`) and ``topic_type_hash`` (``RIHS01_...``);
messages with log time = receive time and publish time = the publisher's source timestamp
(both ns since the epoch). Chunks are zstd-compressed.

Crash safety: a chunk is closed and handed to the OS when it holds ``chunk_size`` bytes
(uncompressed) or when its first message is ``chunk_interval_s`` old (checked on every write
and by :meth:`McapLogWriter.poll`, which a recorder calls from a timer). After SIGKILL the
file therefore holds every message up to the last closed chunk; :mod:`.recover` rewrites such
a file into a complete one. :meth:`McapLogWriter.close` writes the summary (schemas, channels,
statistics, chunk indexes) and footer.
"""
from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from .definitions import DefinitionCache
from .errors import TopicError, UnknownTopicError, WriterClosedError, WriterOptionsError
from .qos import qos_yaml

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
LIBRARY = "quad_mpc_ros mcap_io (python mcap)"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


@dataclass(frozen=True)
class WriterOptions:
    """Chunking and durability of an MCAP log.

    chunk_size: uncompressed bytes after which a chunk is closed (> 0).
    chunk_interval_s: seconds after which an open chunk is closed (> 0): bounds the data lost
        on SIGKILL.
    compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
    fsync: also fsync after each closed chunk (survives power loss, costs a disk flush).

    Raises WriterOptionsError (a ValueError) for a chunk size or interval that is not > 0, or
    an unknown compression.
    """

    chunk_size: int = 1024 * 1024
    chunk_interval_s: float = 1.0
    compression: str = "zstd"
    fsync: bool = False

    def __post_init__(self) -> None:
        try:
            size_ok = int(self.chunk_size) > 0
            interval_ok = float(self.chunk_interval_s) > 0.0  # NaN is not > 0
        except (TypeError, ValueError):
            size_ok = interval_ok = False
        if not size_ok:
            raise WriterOptionsError(f"chunk_size: must be > 0 bytes, got {self.chunk_size!r}")
        if not interval_ok:
            raise WriterOptionsError(
                f"chunk_interval_s: must be > 0 s, got {self.chunk_interval_s!r}"
            )
        if self.compression not in _COMPRESSION:
            raise WriterOptionsError(
                f"compression: must be one of {sorted(_COMPRESSION)}, got {self.compression!r}"
            )


@dataclass(frozen=True)
class ChannelInfo:
    """One registered topic: MCAP channel id, type, and what went into its metadata."""

    channel_id: int
    topic: str
    type_name: str
    schema_encoding: str
    qos_profiles_yaml: str
    type_hash: str


class McapLogWriter:
    """Writes raw CDR messages into a rosbag2-style MCAP file (see module docstring).

    Use as a context manager or call :meth:`close`. Not thread-safe: call from one thread
    (an rclpy single-threaded executor, say). The constructor creates missing parent
    directories and raises OSError when the file cannot be created.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        options: WriterOptions | None = None,
        definitions: DefinitionCache | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.path = Path(path)
        self.options = options or WriterOptions()
        self._definitions = definitions or DefinitionCache()
        self._clock = clock
        if self.path.parent and not self.path.parent.exists():
            self.path.parent.mkdir(parents=True, exist_ok=True)
        # held open for the writer's lifetime and closed by close() / __exit__
        self._file = open(self.path, "wb")  # noqa: SIM115
        self._writer = Writer(
            self._file,
            chunk_size=int(self.options.chunk_size),
            compression=_COMPRESSION[self.options.compression],
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._sync()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, ChannelInfo] = {}
        self._sequence: dict[int, int] = {}
        self._chunk_opened: float | None = None
        self._written_offset = self._file.tell()
        self.message_count = 0
        self.payload_bytes = 0
        self.chunks_closed = 0
        self.closed = False

    # -- registration -------------------------------------------------------------------
    def add_topic(
        self,
        topic: str,
        type_name: str,
        qos_profiles: Iterable[Mapping[str, Any]] | str = (),
        type_hash: str = "",
    ) -> ChannelInfo:
        """Register ``topic`` of ``type_name`` (``pkg/msg/Type``); returns its channel.

        ``qos_profiles``: offered profiles (dicts from :mod:`.qos`) or ready YAML text.
        ``type_hash``: RIHS01 string as rclpy reports it; if empty, the hash from the
        installed type description is used when available. Registering a topic again returns
        the existing channel. Raises TopicError (a ValueError) for a relative topic name or a
        different type for a known topic, WriterClosedError after :meth:`close`.
        """
        self._check_open()
        if not topic or not topic.startswith("/"):
            raise TopicError(f"topic: must be an absolute topic name, got {topic!r}")
        known = self._channels.get(topic)
        if known is not None:
            if known.type_name != type_name:
                raise TopicError(
                    f"type_name: topic {topic} already recorded as {known.type_name}, not {type_name}"
                )
            return known
        definition = self._definitions.definition_or_empty(type_name)
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name=type_name, encoding=definition.encoding, data=definition.text.encode("utf-8")
            )
            self._schemas[type_name] = schema_id
        qos_text = qos_profiles if isinstance(qos_profiles, str) else qos_yaml(qos_profiles)
        type_hash = type_hash or self._definitions.type_hash(type_name) or ""
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding=MESSAGE_ENCODING,
            schema_id=schema_id,
            metadata={"offered_qos_profiles": qos_text, "topic_type_hash": type_hash},
        )
        info = ChannelInfo(channel_id, topic, type_name, definition.encoding, qos_text, type_hash)
        self._channels[topic] = info
        self._sequence[channel_id] = 0
        self._after_write()
        return info

    @property
    def channels(self) -> dict[str, ChannelInfo]:
        """Registered topics by name (a copy)."""
        return dict(self._channels)

    # -- writing ------------------------------------------------------------------------
    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Append one serialised message of a registered ``topic``.

        ``log_time_ns``: receive time, ns since the epoch; ``publish_time_ns``: publisher's
        source time (defaults to ``log_time_ns``). Raises UnknownTopicError (a KeyError) for an
        unregistered topic, WriterClosedError after :meth:`close`, OSError on a write failure.
        """
        self._check_open()
        info = self._channels.get(topic)
        if info is None:
            raise UnknownTopicError(f"topic {topic!r} is not registered; call add_topic first")
        seq = self._sequence[info.channel_id] = self._sequence[info.channel_id] + 1
        log_time = max(int(log_time_ns), 0)
        publish_time = log_time if publish_time_ns is None else max(int(publish_time_ns), 0)
        self._writer.add_message(
            channel_id=info.channel_id,
            log_time=log_time,
            data=bytes(data),
            publish_time=publish_time,
            sequence=seq & 0xFFFFFFFF,
        )
        self.message_count += 1
        self.payload_bytes += len(data)
        if self._chunk_opened is None:
            self._chunk_opened = self._clock()
        self._after_write()
        self.poll()

    def poll(self) -> bool:
        """Close the open chunk if it is ``chunk_interval_s`` old; True if one was closed.

        A closed writer returns False; raises OSError on a write failure.
        """
        if self.closed or self._chunk_opened is None:
            return False
        if self._clock() - self._chunk_opened < float(self.options.chunk_interval_s):
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and hand everything to the OS.

        Raises WriterClosedError after :meth:`close`, OSError on a write failure.
        """
        self._check_open()
        self._writer.flush()
        self._chunk_opened = None
        self._after_write()
        self._sync()

    def close(self) -> None:
        """Finish the file (last chunk, summary, statistics, footer). Idempotent.

        Raises OSError if the summary cannot be written (the file is closed all the same).
        """
        if self.closed:
            return
        try:
            self._writer.finish()
            self._sync()
        finally:
            self.closed = True
            self._file.close()

    def __enter__(self) -> McapLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ----------------------------------------------------------------------
    def _check_open(self) -> None:
        if self.closed:
            raise WriterClosedError(f"path: MCAP writer for {self.path} is already closed")

    def _after_write(self) -> None:
        """Hand a chunk the mcap writer closed on its own (size bound) to the OS at once."""
        offset = self._file.tell()
        if offset != self._written_offset:
            self.chunks_closed += 1
            self._written_offset = offset
            self._chunk_opened = None  # the mcap writer starts a fresh chunk after one
            self._sync()

    def _sync(self) -> None:
        self._file.flush()
        if self.options.fsync:
            os.fsync(self._file.fileno())
