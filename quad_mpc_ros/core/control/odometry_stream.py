# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Odometry stamps classified: the measured interval, and duplicates, reordering, gaps, jitter
and missing messages counted (docs/maths.md §11.4; ROS-free, used by the guidance loop).

Rules, for a stamp t after the last accepted one t_last (first stamp of the episode t_0):
- t == t_last: a duplicate (a lockstep retry or a driver publishing twice). The guidance
  answers it with the command it sent for t_last; the estimator is not updated.
- t_0 < t < t_last: out of order (dropped: it answers a state older than the one acted on).
- t <= t_0 with t < t_last: time restarted: a new episode (the plant's reset), as before.
- t - t_last > ``gap``: a gap; the state estimate restarts from the measurement (the
  disturbance estimate is held: a wind does not change because messages were lost).
- otherwise the interval h = t - t_last drives the estimator. The stream's period is the median
  of the last :data:`PERIOD_WINDOW` intervals; an interval off it by more than
  ``jitter_tolerance`` counts as jitter, and one of about k periods counts k - 1 messages as
  missing.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, fields
from enum import StrEnum
from typing import NamedTuple

from ..infra.validation import finite_float

#: Intervals the period estimate is the median of.
PERIOD_WINDOW = 15
#: An interval of at least this many periods is taken for missing messages, not jitter.
MISSING_FACTOR = 1.75


class Arrival(StrEnum):
    """What an odometry stamp is, relative to the stream so far."""

    FIRST = "first"
    NEXT = "next"
    DUPLICATE = "duplicate"
    OUT_OF_ORDER = "out_of_order"
    RESTART = "restart"
    GAP = "gap"


@dataclass(frozen=True)
class StreamOptions:
    """``gap`` (s): an interval longer than this restarts the state estimate;
    ``jitter_tolerance``: relative deviation from the period counted as jitter."""

    gap: float = 0.5
    jitter_tolerance: float = 0.25

    def __post_init__(self) -> None:
        for f in fields(self):
            finite_float(getattr(self, f.name), f"StreamOptions.{f.name}", strictly_positive=True)


@dataclass
class StreamCounters:
    """Counts of the stream's imperfections since start (never reset by an episode)."""

    messages: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    gaps: int = 0
    jitter: int = 0
    missing: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counters by name (the keys of ``mpc/status``)."""
        return {f"odom_{f.name}": getattr(self, f.name) for f in fields(self)}


class Observation(NamedTuple):
    """One stamp's classification and, for NEXT and GAP, the interval since the last (s)."""

    arrival: Arrival
    interval: float | None = None


class OdometryStream:
    """Classifies odometry stamps (ns) one by one (module doc); :attr:`counters` counts."""

    def __init__(self, options: StreamOptions = StreamOptions()) -> None:
        self.options = options
        self.counters = StreamCounters()
        self._intervals: deque[float] = deque(maxlen=PERIOD_WINDOW)
        self.restart()

    def restart(self) -> None:
        """Forget the stamps (lifecycle activation): the next stamp is a first one."""
        self._first_ns: int | None = None
        self._last_ns: int | None = None

    @property
    def period(self) -> float | None:
        """The stream's period estimate (s): the median of the recent intervals, or None."""
        if not self._intervals:
            return None
        ordered = sorted(self._intervals)
        return ordered[len(ordered) // 2]

    def observe(self, stamp_ns: int) -> Observation:
        """Classify ``stamp_ns`` and, unless it is a duplicate or out of order, accept it."""
        self.counters.messages += 1
        last, first = self._last_ns, self._first_ns
        if last is None or first is None:
            self._first_ns = self._last_ns = stamp_ns
            return Observation(Arrival.FIRST)
        if stamp_ns == last:
            self.counters.duplicates += 1
            return Observation(Arrival.DUPLICATE)
        if stamp_ns < last:
            if stamp_ns > first:
                self.counters.out_of_order += 1
                return Observation(Arrival.OUT_OF_ORDER)
            self._first_ns = self._last_ns = stamp_ns
            return Observation(Arrival.RESTART)
        self._last_ns = stamp_ns
        h = (stamp_ns - last) * 1e-9
        if h > self.options.gap:
            self.counters.gaps += 1
            return Observation(Arrival.GAP, h)
        self._account(h)
        return Observation(Arrival.NEXT, h)

    def _account(self, h: float) -> None:
        """Jitter and missing-message counts for an accepted interval h (s)."""
        period = self.period
        if period is not None and period > 0.0:
            ratio = h / period
            if ratio >= MISSING_FACTOR:
                self.counters.missing += round(ratio) - 1
            elif abs(ratio - 1.0) > self.options.jitter_tolerance:
                self.counters.jitter += 1
        self._intervals.append(h)
