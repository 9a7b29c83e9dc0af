# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Guidance fed odometry at any rate, with imperfect streams (docs/maths.md §11.4).

:func:`fly_stream` flies the project's nonlinear plant (eqs. 4-5, RK4) under
:class:`~..control.control_loop.GuidanceLoop` — the node's control step — answering every
odometry message of a stream at ``rate`` Hz: the plant integrates over each measured interval
with the last command held, as a vehicle does between messages. :class:`StreamSpec` adds
jitter (intervals uniform in [1 - j, 1 + j] / rate), drop-out (a message lost: the vehicle
flies on with the held command and the next interval is longer) and one gap, and a constant
wind force the offset-free estimate must find. The MPC's period T stays its own.
``latency`` delays each command: the answer to the message stamped t reaches the vehicle at
t + latency (the odometry is that old when the MPC solves, the node's clock reading t +
latency), so with latency compensation on the loop can predict over it.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..control.control_loop import GuidanceLoop, LatencyOptions
from ..control.guidance import SetpointTarget
from ..control.mpc import MPC, MpcOptions
from ..control.weights import PAPER_LEARNED, WeightSet
from ..infra.validation import finite_float
from ..model import frames
from ..model.dynamics import step
from ..model.params import QuadParams
from ..model.sampling import SamplingSpec, schedule_times
from .episode import hover_state

#: Rates (Hz) the goals are measured at.
RATES = (10.0, 50.0, 100.0, 250.0)


@dataclass(frozen=True)
class StreamSpec:
    """An odometry stream and its flight: ``rate`` (Hz), ``jitter`` (relative, e.g. 0.5 for
    +-50 %), ``dropout`` (probability a message is lost), ``gap`` (s without messages, starting
    at ``gap_at`` s; 0: none), ``duration`` (s), ``step`` (m, the setpoint change along x from
    hover at the origin), ``wind`` (3,) constant world force (N), ``seed``, ``latency`` (s from
    a message's stamp to its command taking effect)."""

    rate: float = 10.0
    jitter: float = 0.0
    dropout: float = 0.0
    gap: float = 0.0
    gap_at: float = 10.0
    duration: float = 23.0
    step: float = 1.0
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0
    latency: float = 0.0

    def __post_init__(self) -> None:
        self.sampling()  # rate, jitter, dropout and gap checked where they are defined
        finite_float(self.duration, "duration", strictly_positive=True)
        finite_float(self.latency, "latency", minimum=0.0)

    def sampling(self) -> SamplingSpec:
        """The stream's sampling schedule (core.model.sampling). Raises ValidationError."""
        return SamplingSpec(self.rate, self.jitter, self.dropout, self.gap, self.gap_at, self.seed)

    def stamps(self) -> np.ndarray:
        """The stream's message times (s, increasing, first 0): jittered intervals, lost
        messages removed, the gap cut out (core.model.sampling, the realtime plant node's
        schedule; one block of draws sized to cover the flight)."""
        block = int(math.ceil(self.duration * self.rate * 1.6)) + 2
        return schedule_times(self.sampling(), self.duration, block)


@dataclass(frozen=True)
class StreamFlight:
    """What a flight showed: ``final_error`` (m, distance to the setpoint at the end),
    ``max_tilt`` (rad), ``max_tilt_step`` (rad, the largest change of tilt between messages),
    ``disturbance`` (3,) final d̂ (N), ``messages``, ``counts`` (the stream counters)."""

    final_error: float
    max_tilt: float
    max_tilt_step: float
    disturbance: tuple[float, ...]
    messages: int
    counts: dict[str, int] = field(default_factory=dict)


def fly_stream(spec: StreamSpec, weights: WeightSet = PAPER_LEARNED,
               params: QuadParams = QuadParams(), options: MpcOptions = MpcOptions(offset_free=True),
               substeps_per_s: float = 400.0,
               latency: LatencyOptions = LatencyOptions()) -> StreamFlight:
    """Fly ``spec`` (module doc): hover at the origin, setpoint ``spec.step`` m along x.
    The plant's RK4 uses about ``substeps_per_s`` sub-steps per second of every interval;
    ``latency``: the loop's latency compensation (off by default). A flight that tips past
    90° or leaves the finite numbers ends there (its figures are of that moment)."""
    source = SetpointTarget(20.0)
    source.set_goal([spec.step, 0.0, 0.0, 0.0])
    loop = GuidanceLoop(MPC(params, weights.q, weights.r, options=options), source, latency=latency)
    x, wind = hover_state((0.0, 0.0, 0.0)), np.array(spec.wind, dtype=float)
    times = spec.stamps()
    delay = int(round(spec.latency * 1e9))
    in_force, pending = loop.hover.copy(), deque[tuple[float, np.ndarray]]()
    tilt_prev, max_tilt, max_jump = 0.0, 0.0, 0.0
    for i, t in enumerate(times):
        v_b, w_b = _body_twist(x)
        ns = int(round(t * 1e9))
        pending.append((t + spec.latency, loop.step(x, v_b, w_b, ns, ns + delay).u))
        tilt = math.acos(max(-1.0, min(1.0, math.cos(x[3]) * math.cos(x[4]))))
        max_tilt, max_jump = max(max_tilt, tilt), max(max_jump, abs(tilt - tilt_prev))
        tilt_prev = tilt
        end = times[i + 1] if i + 1 < len(times) else spec.duration
        x, in_force = _fly_interval(x, in_force, pending, t, end, params, wind, substeps_per_s)
        if not (np.all(np.isfinite(x)) and math.cos(x[3]) * math.cos(x[4]) > 0.0):
            break  # tipped over: the rest would be numbers of a crash
    err = float(np.linalg.norm(x[0:3] - [spec.step, 0.0, 0.0]))
    counts = loop.stream.counters.as_dict()
    return StreamFlight(err, max_tilt, max_jump, tuple(loop.mpc.disturbance.tolist()), len(times), counts)


def _fly_interval(x: np.ndarray, in_force: np.ndarray, pending: deque[tuple[float, np.ndarray]],
                  start: float, end: float, params: QuadParams, wind: np.ndarray,
                  substeps_per_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the plant over [start, end] s (eqs. 4-5, RK4) with the command in force,
    switching to each pending command (arrival s, u) as it arrives; (state, command in force).
    Without latency the newest command arrives at ``start`` and flies the whole interval."""
    cursor = start
    while pending and pending[0][0] <= end:
        arrival, u = pending.popleft()
        if arrival > cursor:
            x = _integrate(x, in_force, params, arrival - cursor, wind, substeps_per_s)
            cursor = arrival
        in_force = u
    if end > cursor:
        x = _integrate(x, in_force, params, end - cursor, wind, substeps_per_s)
    return x, in_force


def _integrate(x: np.ndarray, u: np.ndarray, params: QuadParams, h: float, wind: np.ndarray,
               substeps_per_s: float) -> np.ndarray:
    return step(x, u, params, h, max(1, int(math.ceil(h * substeps_per_s))), wind)


def _body_twist(x: np.ndarray) -> tuple[list[float], list[float]]:
    """Body velocity and rates of state x (for the loop's range checks)."""
    _, _, v_b, w_b = frames.state_to_odometry(x)
    return v_b.tolist(), w_b.tolist()
