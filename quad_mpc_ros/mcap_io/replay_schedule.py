# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The replay's plan and timing: which recorded topics go out where, with which QoS, when
each message is due, and when to start (waiting for subscribers).

- :func:`plan_replay`: selected topics (``topics`` / ``exclude``), their targets (``remap``),
  the QoS to offer (reliable / transient-local only if every recorded publisher offered it,
  :func:`~.qos.adapt_request_to_offers`), and whether a recorded ``/clock`` is dropped because
  the log time is published instead.
- :class:`PlaybackTimeline`: a message of log time ``t`` is due ``(t - t0) / rate`` seconds
  after the pass started; the log time published on ``/clock`` between messages follows it.
- :func:`next_wait`, :func:`subscriber_wait`: the worker's sleeping and starting decisions.

No rclpy import: times are monotonic seconds and nanosecond log times.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from .qos import adapt_request_to_offers, parse_qos_yaml
from .reader import TopicInfo
from .replay_settings import ReplaySettings

CLOCK_TOPIC = "/clock"
NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class ReplayTopic:
    """One recorded topic to replay: published on ``target`` with the QoS policies (rmw ints)."""

    source: str
    target: str
    type_name: str
    reliability: int
    durability: int
    message_count: int


@dataclass(frozen=True)
class ReplayPlan:
    """The topics to replay (recorded order) and whether a recorded ``/clock`` was dropped."""

    topics: tuple[ReplayTopic, ...]
    clock_dropped: bool = False


def plan_replay(recorded: Mapping[str, TopicInfo], settings: ReplaySettings) -> ReplayPlan:
    """What to replay of ``recorded`` (topic -> info, as ``LogReader.topics``).

    Raises QosProfileError (a ValueError) for a recorded QoS text that does not parse.
    """
    selection = settings.selection
    topics: list[ReplayTopic] = []
    clock_dropped = False
    for topic, info in recorded.items():
        if not selection.wants(topic):
            continue
        if settings.publish_clock and topic == CLOCK_TOPIC:
            clock_dropped = True  # the log time is published on /clock instead
            continue
        reliability, durability = adapt_request_to_offers(parse_qos_yaml(info.qos_profiles_yaml))
        topics.append(ReplayTopic(
            source=topic, target=settings.remap.get(topic, topic), type_name=info.type_name,
            reliability=reliability, durability=durability, message_count=info.message_count,
        ))
    return ReplayPlan(tuple(topics), clock_dropped)


@dataclass(frozen=True)
class PlaybackTimeline:
    """One pass: wall ``wall0_s`` (monotonic s) corresponds to log time ``log0_ns``; ``rate``
    > 0 divides the recorded intervals (2.0 = twice as fast)."""

    wall0_s: float
    log0_ns: int
    rate: float

    def due(self, log_time_ns: int) -> float:
        """Monotonic time (s) at which the message of ``log_time_ns`` is published."""
        return self.wall0_s + (log_time_ns - self.log0_ns) / 1e9 / self.rate

    def log_time_at(self, wall_s: float) -> int:
        """Log time (ns) at monotonic ``wall_s``: what ``/clock`` shows between messages."""
        return self.log0_ns + int((wall_s - self.wall0_s) * self.rate * 1e9)


def next_wait(now_s: float, due_s: float, clock_period_s: float | None) -> float | None:
    """Seconds to sleep before the next check, or None if the message is due now.

    With ``/clock`` published (``clock_period_s`` set) the sleep is cut to one clock period,
    so the clock keeps ticking between sparse messages.
    """
    if now_s >= due_s:
        return None
    if clock_period_s is None:
        return due_s - now_s
    return min(clock_period_s, due_s - now_s)


@dataclass(frozen=True)
class SubscriberWait:
    """The start decision: ``action`` is ``start`` (all matched), ``wait`` or ``give_up``
    (timed out; start anyway with a warning naming ``missing``)."""

    action: str
    missing: tuple[str, ...] = ()


def subscriber_wait(
    counts: Mapping[str, int], need: int, now_s: float, deadline_s: float
) -> SubscriberWait:
    """Decide from the matched subscriber ``counts`` per replayed topic (``need`` 0: no wait)."""
    if need <= 0:
        return SubscriberWait("start")
    missing = tuple(t for t, n in counts.items() if n < need)
    if not missing:
        return SubscriberWait("start")
    if now_s >= deadline_s:
        return SubscriberWait("give_up", missing)
    return SubscriberWait("wait", missing)
