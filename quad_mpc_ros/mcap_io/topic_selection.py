# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Which topics the recorder records and the replay replays: names, patterns, hidden topics.

``topics`` (empty: all) selects, ``exclude`` removes; both hold absolute names or ``fnmatch``
patterns (``/fala/*``). Hidden topics (a name token starting with ``_``, ROS 2 topic naming
design) are recorded only when asked for or named explicitly. No rclpy import: the node
resolves relative names (:meth:`rclpy.node.Node.resolve_topic_name`) before building a
:class:`TopicSelection`.
"""
from __future__ import annotations

import fnmatch
from collections.abc import Iterable
from dataclasses import dataclass

PATTERN_CHARS = "*?["


def matches(topic: str, patterns: Iterable[str]) -> bool:
    """True if ``topic`` equals or ``fnmatch``-es one of ``patterns`` (absolute names)."""
    return any(topic == p or fnmatch.fnmatchcase(topic, p) for p in patterns)


def is_pattern(name: str) -> bool:
    """True if ``name`` holds an ``fnmatch`` wildcard (``*``, ``?``, ``[``)."""
    return any(ch in name for ch in PATTERN_CHARS)


def absolute_pattern(pattern: str) -> str:
    """A pattern made absolute the way the recorder does: ``fala/*`` / ``~/x*`` -> ``/fala/*``.

    Patterns cannot go through ROS name resolution (wildcards are not valid name characters),
    so they are taken as relative to the root.
    """
    return pattern if pattern.startswith("/") else "/" + pattern.lstrip("~/")


def absolute_name(name: str) -> str:
    """``name`` with exactly one leading ``/`` (the replay's rule for topics and excludes)."""
    return "/" + str(name).lstrip("/")


def is_hidden(name: str) -> bool:
    """True if a token of ``name`` starts with ``_`` (as rclpy's ``topic_or_service_is_hidden``)."""
    return any(token.startswith("_") for token in name.split("/") if token)


@dataclass(frozen=True)
class TopicSelection:
    """Selection by ``topics`` (empty: all), ``exclude`` and ``include_hidden`` (absolute names)."""

    topics: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ()
    include_hidden: bool = True

    def wants(self, topic: str) -> bool:
        """True if ``topic`` is selected; a hidden topic only with ``include_hidden`` or when
        it is named exactly in ``topics``."""
        if self.topics and not matches(topic, self.topics):
            return False
        if matches(topic, self.exclude):
            return False
        if not self.include_hidden and is_hidden(topic):
            return topic in self.topics
        return True
