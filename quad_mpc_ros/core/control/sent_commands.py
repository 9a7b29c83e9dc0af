# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The commands already sent, for latency compensation (docs/maths.md §11.4).

When odometry is ``age`` s old as the MPC solves, the vehicle has flown that interval on the
commands it got in the meantime: the one in force at the odometry's stamp and each newer one from
when it took effect. When the age exceeds the odometry period several commands are in flight at
once, so holding only the newest one over the whole age (as if it had been in force since the
stamp) predicts with a command the vehicle has not had yet: a 50 Hz stream 100 ms late then
feeds its own answers back five periods early, and the loop diverges. :class:`SentCommands`
keeps when each command takes effect (the node's clock when it was solved plus the expected
compute time) and gives the piecewise-constant inputs over an interval, for the predictor.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np

#: Inputs over an interval: (duration s, u (4,)) in time order.
Segments = Sequence[tuple[float, np.ndarray]]
#: What the MPC predicts over (``MPC.solve``'s ``latency``): s with one input held, or segments.
Latency = float | Segments
#: Commands kept: at 250 Hz, 0.5 s of them (more than the compensation's 0.2 s bound).
MAX_SENT = 128


class SentCommands:
    """Times (ns, a node clock) at which commands (4,) took or take effect, in time order."""

    def __init__(self, maxlen: int = MAX_SENT) -> None:
        self._sent: deque[tuple[int, np.ndarray]] = deque(maxlen=maxlen)

    def __len__(self) -> int:
        return len(self._sent)

    def clear(self) -> None:
        """Forget them (a new episode: the plant's time started again)."""
        self._sent.clear()

    def record(self, effect_ns: int, u: np.ndarray) -> None:
        """Command ``u`` (4,) takes effect at ``effect_ns``. A time before the latest recorded
        one (the clock went back) starts the record again with this command."""
        if self._sent and effect_ns < self._sent[-1][0]:
            self._sent.clear()
        self._sent.append((int(effect_ns), u))

    def segments(self, start_ns: int, end_ns: int,
                 before: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """The inputs over [start_ns, end_ns] as (duration s, u (4,)) in time order: the
        command in force at ``start_ns`` (the newest that took effect at or before it;
        ``before`` when none did), then each newer one from its effect time. Durations are >
        0 and sum to the interval; empty when ``end_ns`` <= ``start_ns``."""
        if end_ns <= start_ns:
            return []
        current, cursor = before, start_ns
        out: list[tuple[float, np.ndarray]] = []
        for effect, u in self._sent:
            if effect <= start_ns:
                current = u
            elif effect < end_ns:
                out.append(((effect - cursor) * 1e-9, current))
                current, cursor = u, effect
            else:
                break
        out.append(((end_ns - cursor) * 1e-9, current))
        return [(d, u) for d, u in out if d > 0.0]

    def average(self, start_ns: int, end_ns: int, before: np.ndarray) -> np.ndarray:
        """The time average (4,) of the inputs over [start_ns, end_ns] (:meth:`segments`):
        the input the estimator's one-interval model was flown on (exact for its "euler"
        model, which is linear in the input over the interval); ``before`` for an empty one."""
        parts = self.segments(start_ns, end_ns, before)
        if not parts:
            return np.asarray(before, dtype=float)
        total = sum(d for d, _ in parts)
        mean = np.zeros(4)
        for d, u in parts:
            mean += (d / total) * np.asarray(u, dtype=float)
        return mean
