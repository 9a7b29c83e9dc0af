# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The tuner's episode protocol with a plant, ROS-free: diagnosis, safety envelope, fly-back.

An episode of Nt steps (``episode_steps``) is Nt + 1 odometry states, stamped 0..Nt in a lockstep
plant (the start state at stamp 0, then one state per step; eq. 14 sums e(1..Nt)). The protocol
is documented for a user's own driver in docs/tuning-protocol.md.

- :func:`diagnose_episode` turns what the tuner saw during a failed attempt (messages received,
  incompatible-QoS events, stamps, states) into one plain sentence naming the cause.
- :class:`~.safety_envelope.SafetyEnvelope` (geofence box, minimum altitude, maximum tilt, speed
  and Euler rate), checked on each state and on the state predicted one look-ahead ahead
  (:mod:`.safety_envelope`). A breach aborts the episode at once with the divergence cost
  (:meth:`~.episode.DivergenceBounds.penalty`).
- :class:`FlyBackEpisode`: the ``fly_back`` episode reset for a vehicle that cannot teleport.
  RETURNING (safe weights, setpoint = the episode's start pose) until the vehicle is within
  ``position`` m and ``velocity`` m/s of the start and has stayed there ``settle_time`` s of
  odometry time; then READY (the adapter sets the candidate weights and the goal and calls
  :meth:`~FlyBackEpisode.begin`); then EPISODE: the next state is t = 0 (not counted), the
  following Nt states are summed (eq. 14); DONE, or ABORTED on an envelope breach. After an
  abort the adapter sets the safe weights and the start again and keeps feeding: the worst
  excess over the envelope is recorded until the vehicle has settled at the start again
  (RECOVERED, the same tolerance). Every time comes from odometry stamps, never a wall clock.

Not thread-safe: the adapter feeds it under its own lock.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..control.tracking import EpisodeAccumulator
from ..errors import ValidationError
from .episode import PAPER_START, DivergenceBounds
from .safety_envelope import EnvelopeWatch, Lookahead, SafetyEnvelope

__all__ = ["ABORTED", "DONE", "EPISODE", "EPISODE_RESETS", "READY", "RECOVERED", "RETURNING",
           "EpisodeProtocol", "FlyBackEpisode", "Lookahead", "SafetyEnvelope", "SettleTolerance",
           "diagnose_episode", "expected_states", "stamp_violations"]

#: fly-back phases, in order (RECOVERED only after ABORTED)
RETURNING, READY, EPISODE, DONE, ABORTED, RECOVERED = (
    "returning", "ready", "episode", "done", "aborted", "recovered")
#: the tuner's ``episode_reset`` choices: the plant's ``reset`` teleports, or the vehicle flies back
EPISODE_RESETS = ("teleport", "fly_back")


def expected_states(steps: int) -> str:
    """The plain-words size of an episode of ``steps`` (Nt) steps."""
    return f"{steps + 1} states (stamps 0..{steps} steps of dt: Nt + 1 with Nt = episode_steps = {steps})"


def diagnose_episode(steps: int, received: int, incompatible_qos: int, saw_zero: bool,
                     states: int, stamps_backwards: int = 0) -> str:
    """The cause of a failed episode attempt in one sentence.

    ``steps``: Nt; ``received``: odometry messages after the reset; ``incompatible_qos``: the
    subscription's incompatible-QoS events so far; ``saw_zero``: a message stamped 0 arrived;
    ``states``: distinct states of the episode so far (the stamp-0 one included);
    ``stamps_backwards``: stamps earlier than their predecessor inside the episode."""
    if received == 0:
        if incompatible_qos:
            return (f"no odometry: the odometry publisher's QoS is incompatible with the tuner's "
                    f"subscription ({incompatible_qos} incompatible-QoS events; e.g. a transient-local or "
                    "deadline requirement the publisher does not offer)")
        return "no odometry at all after the reset: is the plant running and publishing odom?"
    if not saw_zero:
        return (f"{received} odometry messages but none stamped 0 after the reset: a lockstep plant's "
                "reset must restart its stamps at 0 (or use episode_reset fly_back)")
    if stamps_backwards:
        return f"odometry stamps went backwards {stamps_backwards} times inside the episode"
    return f"too few states: {states} received, an episode has {expected_states(steps)}"


@dataclass(frozen=True)
class SettleTolerance:
    """When a returning vehicle counts as at its start: within ``position`` m and ``velocity``
    m/s, continuously for ``settle_time`` s of odometry time. Raises ValidationError if < 0."""

    position: float = 0.1
    velocity: float = 0.1
    settle_time: float = 1.0

    def __post_init__(self) -> None:
        if not (self.position > 0 and self.velocity > 0 and self.settle_time >= 0):
            raise ValidationError("settle tolerance: position, velocity > 0 and settle_time >= 0 needed")

    def within(self, x: np.ndarray, start: np.ndarray) -> bool:
        """Whether state x (12,) is within tolerance of the start position (3,) at rest."""
        return bool(np.linalg.norm(np.asarray(x[0:3]) - start) <= self.position
                    and np.linalg.norm(np.asarray(x[6:9])) <= self.velocity)


@dataclass
class FlyBackEpisode:
    """One ``fly_back`` episode, fed (stamp ns, state (12,) or None) samples (module docstring).

    ``steps``: Nt; ``start``: (3,) start position m; ``target``: (3,) goal m; ``envelope``
    (None: none) checked ``lookahead`` ahead."""

    steps: int
    start: np.ndarray
    target: np.ndarray
    tolerance: SettleTolerance = field(default_factory=SettleTolerance)
    envelope: SafetyEnvelope | None = None
    bounds: DivergenceBounds = field(default_factory=DivergenceBounds)
    lookahead: Lookahead = field(default_factory=Lookahead)
    phase: str = RETURNING
    reason: str | None = None
    start_state: np.ndarray | None = None
    abort_state: np.ndarray | None = None
    _acc: EpisodeAccumulator = field(init=False)
    _watch: EnvelopeWatch | None = field(init=False)
    _inside_since: int | None = field(default=None, init=False)
    _last_ns: int | None = field(default=None, init=False)
    backwards: int = 0
    received: int = 0

    def __post_init__(self) -> None:
        self.start = np.asarray(self.start, float)[:3]
        self.target = np.asarray(self.target, float)[:3]
        self._acc = EpisodeAccumulator(self.steps)
        self._watch = None if self.envelope is None else EnvelopeWatch(self.envelope, self.lookahead)

    @property
    def states(self) -> int:
        """States of the episode so far (its t = 0 state included)."""
        return 0 if self._acc.last_stamp_ns is None else 1 + len(self._acc.errors)

    def begin(self) -> None:
        """READY -> EPISODE: the candidate weights and goal are set; the next state is t = 0.
        Raises ValidationError outside READY."""
        if self.phase != READY:
            raise ValidationError(f"begin() in phase {self.phase}, expected {READY}")
        self.phase = EPISODE
        if self._watch is not None:
            self._watch.tracking = True  # the worst excess of the episode (and its recovery)

    def feed(self, stamp_ns: int, state: np.ndarray | None) -> str:
        """Account one odometry sample; returns the phase after it."""
        self.received += 1
        if self._last_ns is not None and stamp_ns <= self._last_ns:
            self.backwards += stamp_ns < self._last_ns
            return self.phase  # a repeated (lockstep retry) or older stamp: not a new state
        self._last_ns = stamp_ns
        if self.phase == EPISODE:
            self._episode(stamp_ns, state)
            return self.phase
        if state is not None and self._watch is not None and np.all(np.isfinite(state)):
            self._watch.observe(stamp_ns, state)  # intervals (auto look-ahead); worst after an abort
        if self.phase in (RETURNING, ABORTED):
            self._settle(stamp_ns, state, READY if self.phase == RETURNING else RECOVERED)
        return self.phase

    def _settle(self, stamp_ns: int, state: np.ndarray | None, then: str) -> None:
        """Move to phase ``then`` once settled at the start for the settle time."""
        if state is None or not self.tolerance.within(state, self.start):
            self._inside_since = None
            return
        if self._inside_since is None:
            self._inside_since = stamp_ns
        if (stamp_ns - self._inside_since) * 1e-9 >= self.tolerance.settle_time:
            self.phase = then
            if self._watch is not None:
                self._watch.tracking = False

    def _episode(self, stamp_ns: int, state: np.ndarray | None) -> None:
        if state is None or not np.all(np.isfinite(state)):
            self._abort("unusable (non-finite) odometry", state)
            return
        if self._acc.last_stamp_ns is None:
            self.start_state = np.asarray(state, float).copy()
        self._acc.add(stamp_ns, state[0:3], self.target)  # t = 0 is not counted (eq. 14)
        why = self._watch.check(stamp_ns, state) if self._watch is not None else None
        if why is None and self.bounds.exceeded(state, self.target):
            why = "diverged (docs/maths.md §7 bounds)"
        if why is not None:
            self._abort(why, state)
        elif self._acc.done:
            self.phase = DONE

    def _abort(self, reason: str, state: np.ndarray | None) -> None:
        self.phase, self.reason, self._inside_since = ABORTED, reason, None
        self.abort_state = None if state is None else np.asarray(state, float).copy()

    def start_offset(self) -> tuple[float, float]:
        """(position m, speed m/s) of the episode's t = 0 state off the start at rest (nan before)."""
        if self.start_state is None:
            return math.nan, math.nan
        x = self.start_state
        return float(np.linalg.norm(x[0:3] - self.start)), float(np.linalg.norm(x[6:9]))

    def abort_excess(self) -> float:
        """Largest relative excess over the envelope of the state that aborted (0 if none or
        inside: a predicted breach; inf if unusable)."""
        if self.abort_state is None or self.envelope is None:
            return 0.0 if self.reason is None or self.envelope is None else math.inf
        return self.envelope.worst_excess(self.abort_state)

    def worst_excess(self) -> float:
        """Largest relative excess over the envelope of any state from t = 0 on, the states
        after an abort included until RECOVERED (0.1 = 10 % beyond; 0 without an envelope)."""
        return 0.0 if self._watch is None else self._watch.worst

    def cost(self) -> float:
        """Eq. 14 over the episode (m^2); an aborted episode costs the divergence penalty."""
        return self.bounds.penalty(self.steps) if self.phase in (ABORTED, RECOVERED) else self._acc.cost


@dataclass(frozen=True)
class EpisodeProtocol:
    """How the tuner starts each episode: ``reset`` (one of :data:`EPISODE_RESETS`), and for
    ``fly_back`` the ``start`` position (3,) m, the settle ``tolerance``, the ``envelope``
    (None: none) and its ``lookahead``. Raises ValidationError for an unknown reset or a bad
    start."""

    reset: str = "teleport"
    start: tuple[float, float, float] = PAPER_START
    tolerance: SettleTolerance = field(default_factory=SettleTolerance)
    envelope: SafetyEnvelope | None = None
    lookahead: Lookahead = field(default_factory=Lookahead)

    def __post_init__(self) -> None:
        if self.reset not in EPISODE_RESETS:
            raise ValidationError(f"episode_reset must be one of {EPISODE_RESETS}, got {self.reset!r}")
        if len(self.start) != 3 or not all(math.isfinite(v) for v in self.start):
            raise ValidationError(f"start position: need 3 finite values, got {self.start}")

    def fly_back(self, steps: int, target: np.ndarray) -> FlyBackEpisode:
        """A new fly-back episode of ``steps`` (Nt) steps towards ``target`` (3,) m."""
        return FlyBackEpisode(steps, np.asarray(self.start, float), target, self.tolerance, self.envelope,
                              lookahead=self.lookahead)


def stamp_violations(stamps_ns: list[int], steps: int, dt_ns: int | None = None) -> list[str]:
    """Protocol violations of the odometry stamps (ns) received after a ``reset``, in plain words
    (empty: a valid teleport episode of ``steps`` steps, Nt + 1 states stamped 0..Nt dt).

    ``dt_ns``: the expected step (None: the first step after 0). Repeated stamps are retries."""
    out: list[str] = []
    if not stamps_ns:
        return ["no odometry after the reset"]
    distinct = [s for i, s in enumerate(stamps_ns) if i == 0 or s != stamps_ns[i - 1]]
    if distinct[0] != 0:
        out.append(f"the first stamp after the reset is {distinct[0] * 1e-9:.3f} s, not 0: reset must "
                   "restart "
                   "the stamps at 0 (or tune with episode_reset fly_back)")
    back = sum(b < a for a, b in zip(distinct, distinct[1:], strict=False))
    if back:
        out.append(f"stamps went backwards {back} times")
    step = dt_ns if dt_ns is not None else (distinct[1] - distinct[0] if len(distinct) > 1 else None)
    if step and distinct[0] == 0 and any(s != k * step for k, s in enumerate(distinct)):
        out.append(f"stamps are not k * dt (dt = {step * 1e-9:.3f} s): a step was skipped or the "
                   "period drifts")
    if len(distinct) < steps + 1:
        out.append(f"too few states: {len(distinct)} received, an episode has {expected_states(steps)}")
    return out
