# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""MCAP logging in the rosbag2 conventions: definitions, writer, reader, recovery.

ROS-free (no rclpy import at module level): ``quad-mpc report`` and ``quad-mpc mcap`` use it
without a ROS installation; the recorder and replay nodes wrap it.

- :class:`~.writer.McapLogWriter` / :class:`~.writer.WriterOptions`: raw CDR -> MCAP file.
- :class:`~.reader.LogReader`: topics, messages (raw), ``decode`` (ROS-free, from the embedded
  schema); :func:`~.reader.deserialize_ros` for native rclpy objects.
- :func:`~.recover.recover`: salvage a file cut short by a crash.
- :mod:`.errors`: the exceptions raised on purpose (all :class:`~.errors.McapIoError`).
"""
from .errors import (
    DefinitionNotFoundError,
    McapIoError,
    McapLogError,
    QosProfileError,
    TopicError,
    TruncatedLogError,
    TypeNameError,
    UnknownTopicError,
    WriterClosedError,
    WriterOptionsError,
)
from .reader import LogMessage, LogReader, TopicInfo, deserialize_ros
from .recover import RecoveryReport, recover
from .writer import McapLogWriter, WriterOptions

__all__ = [
    "LogMessage", "LogReader", "McapLogError", "TopicInfo", "TruncatedLogError", "deserialize_ros",
    "RecoveryReport", "recover", "McapLogWriter", "WriterOptions",
    "McapIoError", "WriterOptionsError", "WriterClosedError", "TopicError", "UnknownTopicError",
    "TypeNameError", "DefinitionNotFoundError", "QosProfileError",
]
