# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The recorder's validated parameters and its default output file name.

No rclpy import: the node reads its ROS parameters into a mapping and builds
:class:`RecorderSettings` from it (:meth:`RecorderSettings.from_parameters`), which raises a
ConfigError (chunking and compression: WriterOptionsError; both ValueErrors) naming the
parameter for a bad value.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from ..core.errors import ConfigError
from .errors import WriterOptionsError
from .writer import WriterOptions

COMPRESSIONS = ("zstd", "lz4", "none")

# ROS parameter defaults (floats accept integer overrides; None = empty string array)
PARAMETER_DEFAULTS: dict[str, Any] = {
    "output": "",
    "topics": None,
    "exclude": None,
    "include_hidden": False,
    "discovery_period": 0.5,
    "settle_time": 1.0,
    "qos_depth": 1000,
    "chunk_size": 1024 * 1024,
    "chunk_interval": 1.0,
    "compression": "zstd",
    "fsync": False,
    "status_period": 10.0,
}


def default_output_path(now: datetime | None = None, root: str | os.PathLike[str] = "runs") -> Path:
    """``runs/<YYYYmmdd-HHMMSS>.mcap``, with ``-1``, ``-2``... appended if it exists."""
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    path = Path(root) / f"{stamp}.mcap"
    n = 1
    while path.exists():
        path = Path(root) / f"{stamp}-{n}.mcap"
        n += 1
    return path


@dataclass(frozen=True)
class RecorderSettings:
    """Recorder parameters (see ``nodes/recorder_node``); times in s, sizes in bytes.

    ``topics`` / ``exclude`` are absolute names or patterns (the node resolves them).
    """

    output: Path
    topics: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ()
    include_hidden: bool = False
    discovery_period: float = 0.5
    settle_time: float = 1.0
    qos_depth: int = 1000
    writer: WriterOptions = WriterOptions()
    status_period: float = 10.0

    def __post_init__(self) -> None:
        if self.qos_depth <= 0:
            raise ConfigError(f"qos_depth: must be > 0, got {self.qos_depth}")
        if not self.discovery_period > 0.0:
            raise ConfigError(f"discovery_period: must be > 0 s, got {self.discovery_period}")
        if self.settle_time < 0.0:
            raise ConfigError(f"settle_time: must be >= 0 s, got {self.settle_time}")

    @property
    def poll_period(self) -> float:
        """s: how often the writer closes a chunk that is ``chunk_interval`` old."""
        return min(0.25, self.writer.chunk_interval_s / 4.0)

    @classmethod
    def from_parameters(
        cls, p: Mapping[str, Any], topics: tuple[str, ...] = (), exclude: tuple[str, ...] = ()
    ) -> RecorderSettings:
        """Validated settings from raw parameter values ``p`` (keys of PARAMETER_DEFAULTS) and
        the resolved ``topics`` / ``exclude``. Raises WriterOptionsError
        (chunking, compression) or ConfigError (the others), both ValueErrors, naming the bad
        parameter."""
        if int(p["chunk_size"]) <= 0:
            raise WriterOptionsError(f"chunk_size: must be > 0 bytes, got {p['chunk_size']}")
        if not float(p["chunk_interval"]) > 0.0:
            raise WriterOptionsError(f"chunk_interval: must be > 0 s, got {p['chunk_interval']}")
        if p["compression"] not in COMPRESSIONS:
            raise WriterOptionsError(f"compression: must be zstd, lz4 or none, got {p['compression']!r}")
        writer = WriterOptions(
            chunk_size=int(p["chunk_size"]),
            chunk_interval_s=float(p["chunk_interval"]),
            compression=str(p["compression"]),
            fsync=bool(p["fsync"]),
        )
        return cls(
            output=Path(p["output"]) if p["output"] else default_output_path(),
            topics=tuple(topics),
            exclude=tuple(exclude),
            include_hidden=bool(p["include_hidden"]),
            discovery_period=float(p["discovery_period"]),
            settle_time=float(p["settle_time"]),
            qos_depth=int(p["qos_depth"]),
            writer=writer,
            status_period=float(p["status_period"]),
        )
