# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Domain exceptions of the MCAP logging package (``quad_mpc_ros.mcap_io``).

Every exception derives from :class:`McapIoError`, itself a
:class:`quad_mpc_ros.core.errors.QuadMpcError`, so ``except QuadMpcError`` handles anything the
library raises on purpose. Each also derives from the built-in type callers caught before
these classes existed (``ValueError`` for bad arguments and unreadable files, ``KeyError`` for
an unregistered topic, ``LookupError`` for a missing interface file), so existing ``except``
clauses keep working.

Hierarchy::

    McapIoError
    ├── McapLogError (ValueError)           a log cannot be read as asked
    │   └── TruncatedLogError                 no summary/footer, opened without allow_truncated
    ├── WriterOptionsError (ValueError)     bad chunking/compression option
    ├── WriterClosedError (ValueError)      the writer was used after close()
    ├── TopicError (ValueError)             bad topic name, or a known topic with another type
    ├── UnknownTopicError (KeyError)        write() to a topic never registered
    ├── TypeNameError (ValueError)          not a ROS interface type name / unresolvable
    ├── DefinitionNotFoundError (LookupError)  no interface file for a type
    └── QosProfileError (ValueError)        offered_qos_profiles text is not a profile list
"""
from __future__ import annotations

from ..core.errors import QuadMpcError


class McapIoError(QuadMpcError):
    """Base class of every exception ``quad_mpc_ros.mcap_io`` raises on purpose."""


class McapLogError(McapIoError, ValueError):
    """A log that cannot be read as asked: missing, not MCAP, truncated, corrupt, or a message
    that cannot be decoded."""


class TruncatedLogError(McapLogError):
    """A log without summary/footer (writer killed), opened without ``allow_truncated``."""


class WriterOptionsError(McapIoError, ValueError):
    """A writer or recovery option is out of range (chunk size, interval, compression)."""


class WriterClosedError(McapIoError, ValueError):
    """A :class:`~.writer.McapLogWriter` was used after :meth:`~.writer.McapLogWriter.close`."""


class TopicError(McapIoError, ValueError):
    """A topic name is not absolute, or a recorded topic is registered again with another
    type."""


class UnknownTopicError(McapIoError, KeyError):
    """A message was written to a topic that was never registered with ``add_topic``."""

    def __str__(self) -> str:  # KeyError quotes its argument; this one is a sentence
        return str(self.args[0]) if self.args else ""


class TypeNameError(McapIoError, ValueError):
    """Not a ROS interface type name (``pkg/msg/Type``), or its definition cannot be built
    (dependency recursion too deep)."""


class DefinitionNotFoundError(McapIoError, LookupError):
    """No interface file for a type in any ament prefix."""


class QosProfileError(McapIoError, ValueError):
    """``offered_qos_profiles`` text that is not YAML or not a list of profile mappings."""
