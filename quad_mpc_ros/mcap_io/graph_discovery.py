# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The recorder's decisions on the ROS graph: when to start subscribing, and with which QoS.

- :class:`GraphSettler`: at start, subscribe to nothing until the selected publishers seen in
  the graph have not changed for ``settle_s`` seconds (at most ``5 * settle_s``), so a recorder
  started next to running nodes subscribes to all of their topics in the same discovery round.
- :func:`plan_topic`: subscribe a new topic with the QoS its publishers offer (rosbag2's rule,
  :func:`~.qos.adapt_request_to_offers`), or re-subscribe one whose new publisher needs a
  weaker QoS (best effort / volatile) to be heard.

No rclpy import: offers are the profile dicts of :func:`~.qos.profile_to_dict`, policies the
rmw integers of :mod:`.qos`, times plain seconds from any monotonic clock.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..core.errors import ConfigError
from .qos import DURABILITY, RELIABILITY, adapt_request_to_offers

Policy = tuple[int, int]  # (reliability, durability) as rmw integers
SETTLE_LIMIT_FACTOR = 5.0  # settle gives up after this many settle times

_RELIABILITY_NAMES = {v: k for k, v in RELIABILITY.items()}
_DURABILITY_NAMES = {v: k for k, v in DURABILITY.items()}


class GraphSettler:
    """Start-up gate: settled once the graph snapshot stayed equal for ``settle_s`` seconds.

    ``settle_s`` 0 means settled from the start. Raises ConfigError (a ValueError) for
    ``settle_s < 0``.
    """

    def __init__(self, settle_s: float, started_s: float) -> None:
        if settle_s < 0.0:
            raise ConfigError(f"settle_time: must be >= 0 s, got {settle_s}")
        self.settle_s = float(settle_s)
        self._started = float(started_s)
        self._since = float(started_s)
        self._seen: frozenset | None = None
        self.settled = self.settle_s == 0.0

    def update(self, snapshot: frozenset, now_s: float) -> bool:
        """Feed the current snapshot (e.g. ``{(topic, publisher_count)}``) at ``now_s`` s;
        True once settled (and for ever after)."""
        if self.settled:
            return True
        if snapshot != self._seen:
            self._seen, self._since = snapshot, now_s
        quiet = now_s - self._since >= self.settle_s
        too_long = now_s - self._started >= SETTLE_LIMIT_FACTOR * self.settle_s
        self.settled = quiet or too_long
        return self.settled


def widen_policy(old: Policy, offered: Policy) -> Policy:
    """The weaker of each policy: RELIABLE(1) -> BEST_EFFORT(2), TRANSIENT_LOCAL(1) -> VOLATILE(2).

    A subscription never strengthens: once a best-effort publisher was seen it stays best effort.
    """
    return max(old[0], offered[0]), max(old[1], offered[1])


def policy_label(policy: Policy) -> str:
    """``(1, 2)`` -> ``"reliable, volatile"`` (rmw names; ``unknown`` for other values)."""
    return (f"{_RELIABILITY_NAMES.get(policy[0], 'unknown')}, "
            f"{_DURABILITY_NAMES.get(policy[1], 'unknown')}")


@dataclass(frozen=True)
class TopicPlan:
    """What to do with one topic: ``action`` is ``skip`` (no publisher), ``subscribe``,
    ``resubscribe`` (with the weaker ``policy``) or ``keep``."""

    action: str
    policy: Policy | None = None


def plan_topic(current: Policy | None, offers: Sequence[Mapping[str, Any]]) -> TopicPlan:
    """Decide for a topic subscribed with ``current`` (None: not yet) whose publishers offer
    ``offers`` (profile dicts). Raises KeyError for an offer without reliability/durability."""
    if not offers:
        return TopicPlan("skip")  # only subscribers so far: nothing to record, no QoS to match
    offered = adapt_request_to_offers(offers)
    if current is None:
        return TopicPlan("subscribe", offered)
    wider = widen_policy(current, offered)
    return TopicPlan("keep", current) if wider == current else TopicPlan("resubscribe", wider)


def pick_type_hash(endpoints: Iterable[tuple[str, str]], type_name: str) -> str:
    """The first ``RIHS...`` hash among ``(type_name, hash)`` publisher endpoints of
    ``type_name``; ``""`` if none has one (older middleware)."""
    return next((h for t, h in endpoints if t == type_name and h.startswith("RIHS")), "")
