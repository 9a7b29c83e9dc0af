# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The recorder's write side: received messages into the MCAP writer, stopping cleanly on a
disk error.

rosbag2's times: log time = receive time (the middleware's ``received_timestamp``, wall clock
ns; now if it gives none), publish time = the publisher's ``source_timestamp`` (the log time if
none). The first OSError (disk full, file removed) is logged once and stops recording: the node
keeps running and the chunks already written stay readable (``quad-mpc mcap recover``).

No rclpy import: ``logger`` is anything with ``info`` / ``error`` methods taking a string
(an rclpy logger, or a stub in tests).
"""
from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol

from .writer import McapLogWriter


DRAIN_QUIET_S = 0.2  # s: after a stop, the queues count as drained once this long quiet
DRAIN_MAX_S = 3.0  # s: longest drain after a stop (then the file is finished regardless)


def drain_until_quiet(spin_once: Callable[[], Any], message_count: Callable[[], int],
                      keep_going: Callable[[], bool], quiet_s: float = DRAIN_QUIET_S,
                      max_s: float = DRAIN_MAX_S) -> None:
    """After a stop signal: keep taking what is already queued (the nodes recorded stop first,
    but a fast lockstep loop can leave a backlog) until nothing new arrived for ``quiet_s``
    s, at most ``max_s`` s (or until ``keep_going()`` turns false); then the file is finished.

    ``spin_once`` runs one short executor pass, ``message_count`` gives the messages written.
    """
    deadline = time.monotonic() + max_s
    last, quiet_since = message_count(), time.monotonic()
    while keep_going() and time.monotonic() < deadline:
        spin_once()
        now = time.monotonic()
        if message_count() != last:
            last, quiet_since = message_count(), now
        elif now - quiet_since >= quiet_s:
            return


class Logger(Protocol):
    """The two logger methods the sink uses."""

    def info(self, message: str) -> Any: ...

    def error(self, message: str) -> Any: ...


def message_times(
    info: Mapping[str, Any] | None, now_ns: Callable[[], int] = time.time_ns
) -> tuple[int, int]:
    """``(log_time_ns, publish_time_ns)`` of a received message from its info mapping."""
    info = info or {}
    log_time = int(info.get("received_timestamp") or 0) or now_ns()
    publish_time = int(info.get("source_timestamp") or 0) or log_time
    return log_time, publish_time


class RecordingSink:
    """Writes messages to ``writer`` (file ``output``) until the first OSError."""

    def __init__(self, writer: McapLogWriter, output: Path) -> None:
        self.writer = writer
        self.output = Path(output)
        self.failed = False

    def record(self, topic: str, data: bytes, info: Mapping[str, Any] | None, logger: Logger) -> bool:
        """Write one message; False (and recording stopped) if it could not be written."""
        if self.failed:
            return False
        log_time, publish_time = message_times(info)
        try:
            self.writer.write(topic, data, log_time, publish_time)
        except OSError as exc:
            self._fail(exc, logger)
            return False
        return True

    def poll(self, logger: Logger) -> None:
        """Close a chunk that is ``chunk_interval`` old (see :meth:`McapLogWriter.poll`)."""
        if self.failed:
            return
        try:
            self.writer.poll()
        except OSError as exc:
            self._fail(exc, logger)

    def _fail(self, exc: OSError, logger: Logger) -> None:
        self.failed = True
        logger.error(f"cannot write {self.output}: {exc}; recording stopped")

    def status(self, subscribed: int, elapsed_s: float) -> str:
        """The progress line: messages, subscribed topics, MB written, elapsed s."""
        return (f"{self.writer.message_count} messages on {subscribed} topics, "
                f"{self.writer.payload_bytes / 1e6:.2f} MB in {elapsed_s:.0f} s")

    def close(self, logger: Logger) -> None:
        """Finish the file (summary, statistics, footer) and log its size; idempotent."""
        if self.writer.closed:
            return
        try:
            self.writer.close()
        except OSError as exc:
            logger.error(f"cannot finish {self.output}: {exc}")
            return
        size = self.output.stat().st_size if self.output.exists() else 0
        logger.info(f"closed {self.output}: {self.writer.message_count} messages on "
                    f"{len(self.writer.channels)} topics, {size / 1e6:.3f} MB")
