# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Rewrite a truncated MCAP log (recorder killed: no summary, no footer) into a valid one.

Every record read whole and valid is kept: schemas, channels, metadata, attachments and the
messages of every complete chunk (or complete top-level message, for unchunked files), in
file order with their log/publish times and sequence numbers. The first incomplete or
corrupt record ends the salvage. The output gets a fresh summary (statistics, chunk indexes)
and footer, so every MCAP reader opens it. A complete input is simply re-written.
"""
from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from .errors import McapLogError, WriterOptionsError
from .reader import ScanStatus, _check_path, scan_records

RECOVERED_BY = "recovered by quad_mpc_ros"


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` kept.

    messages / channels / schemas: records written to the output.
    input_complete: the input already had its footer.
    input_size: bytes in the input; salvaged_bytes: prefix of it that was read valid.
    problem: why reading stopped (``""`` for a complete input).
    """

    messages: int
    channels: int
    schemas: int
    input_complete: bool
    input_size: int
    salvaged_bytes: int
    problem: str


def recover(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    chunk_size: int = 1024 * 1024,
) -> RecoveryReport:
    """Salvage ``src`` into a new complete MCAP file ``dst`` (see module docstring).

    Raises McapLogError (a ValueError) if ``src`` is missing, not MCAP or does not start with
    a header, or if ``dst`` is ``src``; WriterOptionsError (a ValueError) for ``chunk_size``
    <= 0; OSError when ``dst`` cannot be written (no partial ``dst`` is left behind).
    """
    src_path, dst_path = Path(src), Path(dst)
    _check_path(src_path)
    if dst_path.exists() and dst_path.resolve() == src_path.resolve():
        raise McapLogError(f"{dst_path}: output must differ from the input")
    if int(chunk_size) <= 0:
        raise WriterOptionsError(f"chunk_size: must be > 0 bytes, got {chunk_size!r}")
    status = ScanStatus()
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    counts = {"messages": 0}
    tmp = dst_path.with_name(dst_path.name + ".partial")
    dst_path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with open(src_path, "rb") as stream, open(tmp, "wb") as out:
            _salvage(stream, Writer(out, chunk_size=int(chunk_size), compression=CompressionType.ZSTD),
                     status, schema_map, channel_map, counts, src_path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, dst_path)
    return RecoveryReport(
        messages=counts["messages"],
        channels=len(channel_map),
        schemas=len(schema_map),
        input_complete=status.complete,
        input_size=status.file_size,
        salvaged_bytes=status.valid_end,
        problem=status.problem,
    )


def _salvage(
    stream: io.BufferedReader,
    writer: Writer,
    status: ScanStatus,
    schema_map: dict[int, int],
    channel_map: dict[int, int],
    counts: dict[str, int],
    src_path: Path,
) -> None:
    """Copy every valid record of ``stream`` into ``writer`` and finish it."""
    started = False
    for record in scan_records(stream, status):
        if isinstance(record, Header):
            library = f"{record.library} ({RECOVERED_BY})" if record.library else RECOVERED_BY
            writer.start(profile=record.profile, library=library)
            started = True
            continue
        if not started:
            raise McapLogError(f"{src_path}: MCAP file does not start with a header record")
        _copy(record, writer, schema_map, channel_map, counts)
    if not started:
        writer.start(profile="ros2", library=RECOVERED_BY)
    writer.finish()


def _copy(
    record: object,
    writer: Writer,
    schema_map: dict[int, int],
    channel_map: dict[int, int],
    counts: dict[str, int],
) -> None:
    """Write one salvaged record, re-numbering schema and channel ids (they restart at 1)."""
    if isinstance(record, Schema):
        if record.id not in schema_map:
            schema_map[record.id] = writer.register_schema(
                name=record.name, encoding=record.encoding, data=record.data
            )
    elif isinstance(record, Channel):
        if record.id not in channel_map:
            schema_id = schema_map.get(record.schema_id, 0) if record.schema_id else 0
            channel_map[record.id] = writer.register_channel(
                topic=record.topic,
                message_encoding=record.message_encoding,
                schema_id=schema_id,
                metadata=dict(record.metadata),
            )
    elif isinstance(record, Message):
        channel_id = channel_map.get(record.channel_id)
        if channel_id is not None:
            writer.add_message(
                channel_id=channel_id,
                log_time=record.log_time,
                data=record.data,
                publish_time=record.publish_time,
                sequence=record.sequence,
            )
            counts["messages"] += 1
    elif isinstance(record, Metadata):
        writer.add_metadata(record.name, dict(record.metadata))
    elif isinstance(record, Attachment):
        writer.add_attachment(
            create_time=record.create_time,
            log_time=record.log_time,
            name=record.name,
            media_type=record.media_type,
            data=record.data,
        )
