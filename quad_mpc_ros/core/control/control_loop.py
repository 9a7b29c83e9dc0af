# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""One control step of the guidance, message-free (ROS-free; ``mpc_node`` is its adapter).

:class:`GuidanceLoop` turns (state, stamp) into a command with the protocol rules the node
used to carry itself:

- bad odometry (range checks, :func:`~.guidance.check_odometry`) is never given to the solver:
  the answer is the hover command [m g clipped to the U1 limits, 0, 0, 0];
- a message with the same stamp and state as the previous answered one (a lockstep retry) gets
  the same command without a new solve;
- stamps are classified by :class:`~.odometry_stream.OdometryStream` (docs/maths.md §11.4):
  a duplicate stamp gets the previous command again (or, after a weight change, a solve
  without an estimator update); a stamp between the episode's first and the latest is out
  of order and dropped (no command); a stamp back at or before the episode's first (the
  plant's reset) starts a new episode: warm start and solver state dropped, exactly like a
  fresh offline episode; after a gap the state estimate restarts (d̂ held); otherwise the
  measured interval drives the estimator;
- latency compensation (``latency``, off by default): the plan starts from the state
  predicted by the odometry's age (``now_ns`` - stamp) plus the expected compute time, over
  the commands the vehicle flew that interval on (each solved command takes effect at its
  ``now_ns`` + compute time: :class:`~.sent_commands.SentCommands`);
- the target comes from a :class:`~.guidance.TargetSource` (a fixed target, or a reference over
  the horizon for trajectories);
- offset-free MPCs get the command actually sent last as the estimator's input (``applied``:
  a hover answer to bad odometry included; with latency compensation the time average of the
  commands in force over the interval); a new episode starts the estimate afresh;
- :attr:`problems` keeps ``last_problem`` per condition and clears it when the condition clears;
- :meth:`GuidanceLoop.status` gives every counter and the latest plan as one frozen
  :class:`GuidanceStatus` (what ``mpc/status`` and ``/diagnostics`` report).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .guidance import OdometryLimits, ProblemLog, StepTarget, TargetSource, check_odometry
from .mpc import MPC, MpcSolution
from .odometry_stream import Arrival, OdometryStream, StreamOptions
from .sent_commands import Segments, SentCommands
from ..errors import ValidationError
from ..infra.validation import finite_float

DEFAULT_LIMITS = OdometryLimits()  # the OdometryLimits defaults (frozen: shared safely)
GOAL_KINDS = ("setpoint", "trajectory")  # what GuidanceLoop.take_goal takes


@dataclass(frozen=True)
class StepResult:
    """Answer of one step: command ``u`` (4,) [N, N, N, N m]; ``solution`` (None for a hover
    answer to bad input, a repeated or a dropped one), ``target`` (None for bad input),
    ``kind`` ('solved' | 'repeated' | 'invalid' | 'dropped': out of order, send nothing) and
    ``new_episode``."""

    u: np.ndarray
    solution: MpcSolution | None
    target: StepTarget | None
    kind: str
    new_episode: bool = False


@dataclass(frozen=True)
class LatencyOptions:
    """Latency compensation (docs/maths.md §11.4): ``enabled``; ``compute_time`` (s) expected
    between the odometry's arrival and the command's effect, added to its age; ``max_age``
    (s): ages are clipped to [0, max_age] (a stale stamp or a clock offset cannot throw the
    prediction far)."""

    enabled: bool = False
    compute_time: float = 0.0
    max_age: float = 0.2

    def __post_init__(self) -> None:
        finite_float(self.compute_time, "LatencyOptions.compute_time", minimum=0.0)
        finite_float(self.max_age, "LatencyOptions.max_age", minimum=0.0)

    def age(self, stamp_ns: int, now_ns: int | None) -> float | None:
        """The prediction horizon (s) for a stamp read at ``now_ns``, or None when off."""
        if not self.enabled or now_ns is None:
            return None
        return min(max((now_ns - stamp_ns) / 1e9 + self.compute_time, 0.0), self.max_age)


@dataclass(frozen=True)
class GuidanceStatus:
    """A snapshot of the guidance (:meth:`GuidanceLoop.status`), plain values only.

    Counters since the loop was built: ``solves``, ``fallback_count``, ``invalid_odom_count``,
    ``episodes``, accepted ``trajectories``, ``rejected_setpoints`` / ``rejected_trajectories``
    and ``ignored_odometry`` (odometry not answered: the node was inactive); ``odometry``: the
    stream's counts (``odom_messages``, ``odom_duplicates``, ``odom_out_of_order``,
    ``odom_gaps``, ``odom_jitter``, ``odom_missing``: :class:`~.odometry_stream.StreamCounters`)
    as (name, count) pairs. ``offset_free``:
    the MPC estimates a disturbance; ``last_problem``: '' when none.

    The plan: ``plan_status`` (the solver's status text, None when the snapshot has no plan:
    bad input, stale odometry), ``method``, ``iterations``, ``solve_time`` (s), ``stage_cost``
    and ``cost`` (eq. 8; nan without a plan); ``disturbance`` d̂ (3,) N, the plan's or else the
    estimator's. The target of the plan, or of the last solved step without one: ``target``
    (4,) and ``goal`` (4,) (x, y, z m, yaw rad; () when none), ``target_mode``
    ('hold' | 'goal' | 'trajectory' | 'none').
    """

    solves: int
    fallback_count: int
    invalid_odom_count: int
    episodes: int
    trajectories: int
    rejected_setpoints: int
    rejected_trajectories: int
    ignored_odometry: int
    odometry: tuple[tuple[str, int], ...]
    offset_free: bool
    last_problem: str
    plan_status: str | None
    method: str
    iterations: int
    solve_time: float
    stage_cost: float
    cost: float
    disturbance: tuple[float, ...]
    target: tuple[float, ...]
    goal: tuple[float, ...]
    target_mode: str


class GuidanceLoop:
    """The MPC, its target source and the per-step bookkeeping (counters, problems)."""

    def __init__(self, mpc: MPC, source: TargetSource, limits: OdometryLimits = DEFAULT_LIMITS,
                 stream: StreamOptions = StreamOptions(),
                 latency: LatencyOptions = LatencyOptions()) -> None:
        self.mpc = mpc
        self.stream = OdometryStream(stream)
        self.latency = latency
        self.source = source
        self.limits = limits
        lim = mpc.params.limits
        self.hover = np.array([min(max(mpc.params.hover_thrust, lim.u1_min), lim.u1_max), 0.0, 0.0, 0.0])
        self.problems = ProblemLog()
        self.solves = 0
        self.fallback_count = 0
        self.invalid_odom_count = 0
        self.episodes = 0
        self.ignored_odometry = 0
        self.accepted = dict.fromkeys(GOAL_KINDS, 0)  # goals taken, by kind
        self.rejected = dict.fromkeys(GOAL_KINDS, 0)  # goals rejected, by kind
        self.last_solved: StepResult | None = None  # the latest solved step (its target)
        self._fresh = True  # no solve since the solver was (re)built or reset
        self._last: StepResult | None = None  # the last solved step: a duplicate stamp's answer
        self._applied: np.ndarray | None = None  # last command sent (the estimator's input)
        self._sent = SentCommands()  # when each command took effect (latency compensation)

    def set_weights(self, q: np.ndarray, r: np.ndarray) -> None:
        """New Q_i, R_i diagonals: one build and the QP set-up now; applies from the next
        solve. Raises ValueError (WeightsError) or LinAlgError and keeps the old ones."""
        self.mpc.set_weights(q, r)
        self.mpc.prepare()
        self._fresh = True
        self._last = None  # a retry after a change is solved again
        self.problems.clear("weights")

    def restart(self) -> None:
        """Forget stamps and the hold pose (lifecycle activate): the next odometry is a start;
        a disturbance estimate starts afresh (no command was sent meanwhile)."""
        self._last = None
        self._applied = None
        self._sent.clear()
        self.stream.restart()
        if self.mpc.estimator is not None:
            self.mpc.estimator.reset()
        self.source.new_episode()

    def invalid(self, stamp_ns: int, reason: str) -> StepResult:
        """Hover answer to unusable odometry (decoding failed, or out of range)."""
        self.invalid_odom_count += 1
        self.problems.set("odometry", f"invalid odometry: {reason}")
        self._last = None
        self._applied = self.hover.copy()
        return StepResult(self.hover.copy(), None, None, "invalid")

    def step(self, x: np.ndarray, body_velocity: Sequence[float], body_rate: Sequence[float],
             stamp_ns: int, now_ns: int | None = None) -> StepResult:
        """Answer the finite state x (12,) (with its body twist, for the range checks) stamped
        ``stamp_ns`` (ns), read at ``now_ns`` (ns, the node's clock; for latency compensation)."""
        try:
            check_odometry(x, body_velocity, body_rate, self.limits)
        except ValueError as exc:
            return self.invalid(stamp_ns, str(exc))
        self.problems.clear("odometry")
        obs = self.stream.observe(stamp_ns)
        if obs.arrival is Arrival.DUPLICATE and self._last is not None:
            prev = self._last  # a lockstep retry or a driver's duplicate: the same answer
            return StepResult(prev.u, prev.solution, prev.target, "repeated")
        if obs.arrival is Arrival.OUT_OF_ORDER:
            self.problems.set("odometry_order", "odometry out of order: a stamp older than the "
                              "latest was dropped")
            return StepResult(self._applied if self._applied is not None else self.hover.copy(),
                              None, None, "dropped")
        new = self._arrival(obs.arrival)
        interval = 0.0 if obs.arrival is Arrival.DUPLICATE else obs.interval
        inputs = self._inputs_in_flight(stamp_ns, now_ns)
        applied = self._applied
        if inputs is not None and interval and applied is not None:
            # the interval was flown on the commands in force then, not on the newest answer
            applied = self._sent.average(stamp_ns - round(interval * 1e9), stamp_ns, applied)
        result = self._solve(x, stamp_ns, interval, inputs, new, applied)
        if inputs is not None and now_ns is not None and result.kind == "solved":
            self._sent.record(now_ns + round(self.latency.compute_time * 1e9), result.u)
        return result

    def _inputs_in_flight(self, stamp_ns: int, now_ns: int | None) -> Segments | None:
        """Latency compensation's inputs: (duration s, u) from the stamp over its age plus the
        compute time (:meth:`LatencyOptions.age`), from the commands sent; None when off."""
        horizon = self.latency.age(stamp_ns, now_ns)
        if horizon is None:
            return None
        before = self._applied if self._applied is not None else self.hover
        return self._sent.segments(stamp_ns, stamp_ns + round(horizon * 1e9), before)

    def _arrival(self, arrival: Arrival) -> bool:
        """Episode and estimator bookkeeping of an accepted stamp; True for a new episode."""
        if arrival is Arrival.GAP and self.mpc.estimator is not None:
            self.mpc.estimator.restart()  # the state estimate restarts, d̂ is held
        if arrival is not Arrival.RESTART:
            return False
        self.episodes += 1
        if not self._fresh:
            self.mpc.reset()
            self.mpc.prepare()
            self._fresh = True
        elif self.mpc.estimator is not None:  # set_weights rebuilt the solver, kept d̂
            self.mpc.estimator.reset()
        self.source.new_episode()
        self._applied = None
        self._sent.clear()
        return True

    def _solve(self, x: np.ndarray, stamp_ns: int, interval: float | None,
               latency: Segments | None, new: bool,
               applied: np.ndarray | None = None) -> StepResult:
        """Solve one accepted step and do its counting (:meth:`step`); ``applied``: the
        estimator's input over the interval (default: the last command sent)."""
        target = self.source.target_for(x, stamp_ns)
        self._fresh = False
        try:  # applied: what the vehicle got last (a hover answer too), for the estimator
            sol = self.mpc.solve(x, target.target if target.reference is None else target.reference,
                                 applied=self._applied if applied is None else applied,
                                 interval=interval, latency=latency)
        except (ValueError, np.linalg.LinAlgError) as exc:  # cannot happen for checked input
            return self.invalid(stamp_ns, f"solver error: {exc}")
        self.solves += 1
        self._applied = sol.u
        if sol.fallback:
            self.fallback_count += 1
            self.problems.set("solver", f"MPC fallback: {sol.status}")
        else:
            self.problems.clear("solver")
        if target.clamped:
            self.problems.set("carrot", f"goal {target.distance:.2f} m away (> max_setpoint_distance "
                                        f"{self.source_max_distance()} m): following a carrot")
        else:
            self.problems.clear("carrot")
        result = StepResult(sol.u, sol, target, "solved", new)
        self._last = result
        self.last_solved = result
        return result

    def ignore(self) -> None:
        """Count an odometry message that is not answered (the node is inactive)."""
        self.ignored_odometry += 1

    def take_goal(self, kind: str, apply: Callable[[], object]) -> str | None:
        """Apply a goal of ``kind`` (``setpoint`` | ``trajectory``) by calling ``apply``; a
        ValueError rejects it: counted in ``rejected[kind]``, the reason kept as the problem
        ``kind`` (``last_problem``) and returned. None: taken (``accepted[kind]`` counted, the
        problem cleared). Raises ValidationError for another ``kind``."""
        if kind not in GOAL_KINDS:
            raise ValidationError(f"goal kind must be one of {GOAL_KINDS}, got {kind!r}")
        try:
            apply()
        except ValueError as exc:
            self.rejected[kind] += 1
            reason = f"{kind} rejected: {exc}"
            self.problems.set(kind, reason)
            return reason
        self.accepted[kind] += 1
        self.problems.clear(kind)
        return None

    def status(self, result: StepResult | None = None) -> GuidanceStatus:
        """The snapshot with the plan of ``result`` (a solved step; None: no plan, the target
        of the last solved step). Reading the plan's costs evaluates the lazy plan (a few
        matrix products): build it only for a reader."""
        sol = result.solution if result is not None else None
        last = result if result is not None else self.last_solved
        tgt = last.target if last is not None else None
        return GuidanceStatus(
            solves=self.solves, fallback_count=self.fallback_count,
            invalid_odom_count=self.invalid_odom_count, episodes=self.episodes,
            trajectories=self.accepted["trajectory"], rejected_setpoints=self.rejected["setpoint"],
            rejected_trajectories=self.rejected["trajectory"], ignored_odometry=self.ignored_odometry,
            odometry=tuple(self.stream.counters.as_dict().items()),
            offset_free=self.mpc.estimator is not None, last_problem=self.problems.last,
            plan_status=sol.status if sol is not None else None,
            method=sol.method if sol is not None else "none",
            iterations=int(sol.iterations) if sol is not None else 0,
            solve_time=float(sol.solve_time) if sol is not None else 0.0,
            stage_cost=float(sol.stage_cost) if sol is not None else math.nan,
            cost=float(sol.cost) if sol is not None else math.nan,
            disturbance=tuple((sol.disturbance if sol is not None else self.mpc.disturbance).tolist()),
            target=tuple(tgt.target.tolist()) if tgt is not None else (),
            goal=tuple(tgt.goal.tolist()) if tgt is not None and tgt.goal is not None else (),
            target_mode=tgt.mode if tgt is not None else "none",
        )

    def source_max_distance(self) -> float:
        """The carrot radius of the target source (m), nan if it has none."""
        return float(getattr(self.source, "max_distance", float("nan")))
