# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The tuner's safety envelope, checked on the measured state and on the state predicted a
look-ahead ahead, ROS-free (docs/tuning-protocol.md, "Safety envelope").

- :class:`SafetyEnvelope`: geofence box, minimum altitude (z, ENU: docs/maths.md §1), maximum
  tilt, speed and Euler rate; :meth:`~SafetyEnvelope.breach` names why a state is outside,
  :meth:`~SafetyEnvelope.excess` says how far (relative: 0.1 = 10 % beyond a limit).
- :func:`predict_state`: the state ahead from the state's own rates: position + velocity * t,
  velocity + acceleration * t (estimated from the last two states) over the look-ahead t;
  Euler angles + their rates * t', Euler rates + their rate of change * t' over t' = one
  odometry interval (the next check).
- :class:`Lookahead`: the horizon; fixed, or auto = the largest recent odometry interval (the
  next check may come that late) plus ``latency`` s (the abort reaching the MPC and the vehicle
  answering the safe weights).
- :class:`EnvelopeWatch`: one stream of odometry samples: measures the intervals, predicts,
  checks, and records the worst excess of the states it is told to track (an episode and the
  recovery after its abort).

A state measured at the limit is already a breach one period late (the next check comes one
odometry interval later, the safe weights act later still); the prediction aborts when the
vehicle *will* leave the envelope within the look-ahead, so the overshoot stays small.

Why two horizons: the attitude is driven by the torques, which the safe weights reverse with
their first command, so tilt and Euler rates are predicted to the next check only (over a
0.4 s look-ahead they aborted 14 of 20 episodes on the realtime plant, none of which tilted
past 0.27 rad: the MPC tilts at its rate limit, 2.1 rad/s, at each episode's start). Position
and velocity are driven through the tilt and keep changing while it reverses: they are
predicted over the full look-ahead.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..errors import ValidationError

#: the default margin (s) added to the measured odometry interval by an auto look-ahead: the
#: abort reaching the MPC (a parameter call, the next solve and plant tick) and the vehicle
#: answering the safe weights; on the realtime plant the speed kept growing for one odometry
#: period (0.1 s, 0.2 s at most) after an abort (docs/tuning-protocol.md, "Measured")
DEFAULT_LATENCY = 0.15
#: odometry intervals the auto look-ahead and the rate estimates look back over
INTERVAL_WINDOW = 20


@dataclass(frozen=True)
class SafetyEnvelope:
    """Where a tuning episode may fly. Box ``geofence_min`` .. ``geofence_max`` (3,) m, z >=
    ``min_altitude`` m (ENU), |phi|, |theta| <= ``max_tilt`` rad, speed <= ``max_speed`` m/s,
    every Euler rate <= ``max_rate`` rad/s. Raises ValidationError for an inconsistent set."""

    geofence_min: tuple[float, float, float] = (-30.0, -30.0, -30.0)
    geofence_max: tuple[float, float, float] = (30.0, 30.0, 30.0)
    min_altitude: float = -math.inf
    max_tilt: float = 1.0
    max_speed: float = 10.0
    max_rate: float = 10.0

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.geofence_min, float), np.asarray(self.geofence_max, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
            raise ValidationError(f"geofence: need min < max per axis, got {lo.tolist()} .. {hi.tolist()}")
        if not (self.max_tilt > 0 and self.max_speed > 0 and self.max_rate > 0):
            raise ValidationError("max_tilt, max_speed and max_rate must be > 0")

    def excess(self, x: np.ndarray) -> dict[str, float]:
        """Relative excess of state x (12,) over each limit (0 inside; 0.1 = 10 % beyond).

        Box and altitude: metres beyond, relative to the box's size on that axis."""
        lo, hi = np.asarray(self.geofence_min, float), np.asarray(self.geofence_max, float)
        p, size = np.asarray(x[0:3], float), hi - lo
        out = {"geofence": float(np.max(np.maximum(np.maximum(lo - p, p - hi), 0.0) / size))}
        out["altitude"] = 0.0 if not math.isfinite(self.min_altitude) else \
            max(0.0, (self.min_altitude - float(x[2])) / float(size[2]))
        out["tilt"] = max(0.0, max(abs(float(x[3])), abs(float(x[4]))) / self.max_tilt - 1.0)
        out["speed"] = max(0.0, float(np.linalg.norm(x[6:9])) / self.max_speed - 1.0)
        out["rate"] = max(0.0, float(np.max(np.abs(x[9:12]))) / self.max_rate - 1.0)
        return out

    def worst_excess(self, x: np.ndarray) -> float:
        """The largest of :meth:`excess` (inf for a non-finite state)."""
        return math.inf if not np.all(np.isfinite(x)) else max(self.excess(x).values())

    def breach(self, x: np.ndarray) -> str | None:
        """The reason x (12,) is outside the envelope (e.g. ``speed 12.3 m/s > 10``), or None."""
        if not np.all(np.isfinite(x)):
            return "non-finite state"
        lo, hi = np.asarray(self.geofence_min, float), np.asarray(self.geofence_max, float)
        p = np.asarray(x[0:3], float)
        if np.any(p < lo) or np.any(p > hi):
            return f"geofence: position {np.round(p, 3).tolist()} outside {lo.tolist()} .. {hi.tolist()}"
        if float(x[2]) < self.min_altitude:
            return f"altitude {float(x[2]):.3f} m < {self.min_altitude}"
        tilt = max(abs(float(x[3])), abs(float(x[4])))
        if tilt > self.max_tilt:
            return f"tilt {tilt:.3f} rad > {self.max_tilt}"
        speed = float(np.linalg.norm(x[6:9]))
        if speed > self.max_speed:
            return f"speed {speed:.3f} m/s > {self.max_speed}"
        rate = float(np.max(np.abs(x[9:12])))
        if rate > self.max_rate:
            return f"rate {rate:.3f} rad/s > {self.max_rate}"
        return None


def predict_state(x: np.ndarray, horizon: float, previous: np.ndarray | None = None,
                  interval: float = math.nan, attitude_horizon: float | None = None) -> np.ndarray:
    """State x (12,) extrapolated from its own rates: position and velocity ``horizon`` s ahead,
    Euler angles and rates ``attitude_horizon`` s ahead (None: ``horizon``).

    Position and Euler angles move with their rates (p + v t, angle + rate t); velocity and
    Euler rates change by their rate of change, estimated from ``previous`` (12,) measured
    ``interval`` s earlier (none without a previous state or a positive finite interval):
    v + (v - v_prev) / interval * t. Returns a new array (12,)."""
    x = np.asarray(x, float)
    t = np.repeat([horizon, horizon if attitude_horizon is None else attitude_horizon], 3)
    out = x.copy()
    out[0:6] = x[0:6] + t * x[6:12]
    if previous is not None and math.isfinite(interval) and interval > 0:
        out[6:12] = x[6:12] + t * (x[6:12] - np.asarray(previous, float)[6:12]) / interval
    return out


def describe(x: np.ndarray) -> str:
    """The enveloped quantities of state x (12,) in words: speed, tilt, largest Euler rate, z."""
    tilt, rate = max(abs(float(x[3])), abs(float(x[4]))), float(np.max(np.abs(x[9:12])))
    return (f"speed {float(np.linalg.norm(x[6:9])):.3f} m/s, tilt {tilt:.3f} rad, rate {rate:.3f} rad/s, "
            f"z {float(x[2]):.3f} m")


@dataclass(frozen=True)
class Lookahead:
    """How far ahead the envelope is checked. ``seconds`` >= 0 fixed (0: the measured state
    only), or None: auto = the largest of the last :data:`INTERVAL_WINDOW` odometry intervals
    plus ``latency`` s. Raises ValidationError for a negative or non-finite value."""

    seconds: float | None = None
    latency: float = DEFAULT_LATENCY

    def __post_init__(self) -> None:
        if self.seconds is not None and not (math.isfinite(self.seconds) and self.seconds >= 0):
            raise ValidationError(f"envelope look-ahead must be >= 0 s (or auto), got {self.seconds}")
        if not (math.isfinite(self.latency) and self.latency >= 0):
            raise ValidationError(f"envelope latency must be >= 0 s, got {self.latency}")

    def horizon(self, intervals: list[float] | deque[float]) -> float:
        """The look-ahead (s) given the recent odometry intervals (s; none measured: latency)."""
        if self.seconds is not None:
            return self.seconds
        return self.attitude_horizon(intervals) + self.latency

    def attitude_horizon(self, intervals: list[float] | deque[float]) -> float:
        """The attitude's look-ahead (s): the largest recent interval (none measured: 0), at
        most :meth:`horizon` (a fixed look-ahead shorter than an interval caps it)."""
        t = max(intervals) if intervals else 0.0
        return t if self.seconds is None else min(t, self.seconds)


@dataclass
class EnvelopeWatch:
    """The envelope over one odometry stream (module docstring). Feed every sample to
    :meth:`observe` (intervals, previous state); :meth:`check` a sample that must stay inside;
    ``tracking`` True: :attr:`worst` keeps the largest excess of the samples seen since."""

    envelope: SafetyEnvelope
    lookahead: Lookahead = field(default_factory=Lookahead)
    tracking: bool = False
    worst: float = 0.0
    _intervals: deque[float] = field(default_factory=lambda: deque(maxlen=INTERVAL_WINDOW))
    _last: tuple[int, np.ndarray] | None = None

    def horizon(self) -> float:
        """The current look-ahead (s)."""
        return self.lookahead.horizon(self._intervals)

    def check(self, stamp_ns: int, x: np.ndarray) -> str | None:
        """Why x (12,) at ``stamp_ns`` breaches the envelope now or within the look-ahead, or
        None; then observes it (call it instead of :meth:`observe`, never both)."""
        why = self.envelope.breach(x)
        if why is None:
            ahead = self.horizon()
            attitude = self.lookahead.attitude_horizon(self._intervals)
            prev, interval = self._previous(stamp_ns)
            why = self.envelope.breach(predict_state(x, ahead, prev, interval, attitude))
            if why is not None:
                why = f"predicted in {ahead:.2f} s (attitude {attitude:.2f} s): {why}; now {describe(x)}"
        self.observe(stamp_ns, x)
        return why

    def observe(self, stamp_ns: int, x: np.ndarray) -> None:
        """Account sample x (12,) at ``stamp_ns`` (later than the last one)."""
        x = np.asarray(x, float)
        if self._last is not None:
            self._intervals.append((stamp_ns - self._last[0]) * 1e-9)
        self._last = (stamp_ns, x.copy())
        if self.tracking:
            self.worst = max(self.worst, self.envelope.worst_excess(x))

    def _previous(self, stamp_ns: int) -> tuple[np.ndarray | None, float]:
        """The last state and the interval to divide its difference by: at least the median
        recent interval, since late realtime ticks bunch up (two messages a few ms apart each
        advanced a full period: over their stamp difference the rate would be inflated)."""
        if self._last is None:
            return None, math.nan
        gap = (stamp_ns - self._last[0]) * 1e-9
        typical = float(np.median(self._intervals)) if self._intervals else gap
        return self._last[1], max(gap, typical)
