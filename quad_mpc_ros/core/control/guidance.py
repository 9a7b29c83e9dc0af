# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""What the guidance flies to, and which inputs it accepts (ROS-free; used by ``mpc_node``).

- :func:`check_odometry`: range checks on a decoded odometry state (bad ones get the hover
  command in the node, never the solver).
- :func:`parse_setpoint`: a setpoint (position, quaternion, frame) -> goal [x, y, z, yaw].
- :class:`SetpointTarget`: the target source of the setpoint interface. Safe start: until a goal
  is set (a setpoint or the explicit ``target`` parameter) it holds the position and yaw of the
  first odometry it sees. Far goals: each step the target is the goal clamped to
  ``max_distance`` from the vehicle (a carrot), so the goal is kept and reached.
- :class:`TargetSource`: the Protocol the node uses, so a trajectory source
  (:class:`~.trajectory.GuidanceTarget`) can replace :class:`SetpointTarget` without touching
  the node's control step.
- :class:`ProblemLog`: ``last_problem`` of the status, per condition, cleared when the condition
  clears.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol
from collections.abc import Sequence

import numpy as np

from ..model import frames
from ..errors import ValidationError
from .reference import Reference
from ..infra.validation import finite_float


@dataclass(frozen=True)
class OdometryLimits:
    """Plausibility bounds of odometry: position (m, any axis), speed (m/s), body rate (rad/s)."""

    max_position: float = 1e4
    max_speed: float = 100.0
    max_rate: float = 100.0

    def __post_init__(self) -> None:
        for name in ("max_position", "max_speed", "max_rate"):
            finite_float(getattr(self, name), name, strictly_positive=True)


def check_odometry(
    x: np.ndarray, body_velocity: Sequence[float], body_rate: Sequence[float], limits: OdometryLimits
) -> None:
    """Range checks of a finite state x (12,) and its body twist (3,), (3,).

    Raises ValidationError with the reason (position beyond ``max_position`` on any axis, speed
    beyond ``max_speed``, a body-rate component beyond ``max_rate``).
    """
    px, py, pz = x[0:3].tolist() if isinstance(x, np.ndarray) else x[0:3]  # floats: per message
    if max(abs(px), abs(py), abs(pz)) > limits.max_position:
        raise ValidationError(f"position {[px, py, pz]} beyond odom_max_position")
    vx, vy, vz = body_velocity
    if math.hypot(vx, vy, vz) > limits.max_speed:
        raise ValidationError("speed beyond odom_max_speed")
    wx, wy, wz = body_rate
    if max(abs(wx), abs(wy), abs(wz)) > limits.max_rate:
        raise ValidationError("body rate beyond odom_max_rate")


def parse_setpoint(
    position: Sequence[float], quaternion: Sequence[float], frame_id: str, world_frame: str,
    current_yaw: float,
) -> np.ndarray:
    """A setpoint -> goal (4,) [x, y, z (m), yaw (rad)].

    ``frame_id`` must be ``world_frame`` or empty (no tf here). A zero quaternion keeps
    ``current_yaw``. Raises ValidationError for non-finite values or another frame.
    """
    values = [float(v) for v in (*position, *quaternion)]
    if not all(math.isfinite(v) for v in values):
        raise ValidationError("non-finite values")
    if frame_id not in ("", world_frame):
        raise ValidationError(f"frame '{frame_id}' is not '{world_frame}'")
    qn = math.sqrt(sum(q * q for q in values[3:7]))
    yaw = float(current_yaw) if qn < 1e-9 else frames.yaw_from_quaternion(values[3:7])
    return np.array(values[0:3] + [yaw])


def carrot(goal: np.ndarray, position: np.ndarray, max_distance: float) -> tuple[np.ndarray, float]:
    """The goal (4,) clamped onto the sphere of ``max_distance`` (m) around ``position`` (3,),
    same direction, goal yaw kept; and the goal's distance (m). Within reach: the goal itself."""
    goal = np.asarray(goal, dtype=float)
    delta = goal[0:3] - position[0:3]
    dist = float(np.linalg.norm(delta))
    if dist <= max_distance:
        return goal.copy(), dist
    return np.append(position[0:3] + delta * (max_distance / dist), goal[3]), dist


@dataclass(frozen=True)
class StepTarget:
    """The target of one control step: ``target`` (4,) given to the MPC, the ``goal`` (4,) it
    leads to (None while holding), ``mode`` ('hold' | 'goal' | 'trajectory'), ``distance`` to
    the goal (m), and ``reference``: a :class:`~.reference.Reference` over the horizon the MPC
    gets instead of ``target`` (trajectories; None for a fixed target)."""

    target: np.ndarray
    goal: np.ndarray | None
    mode: str
    distance: float
    reference: Reference | None = None

    @property
    def clamped(self) -> bool:
        """True when the target is a carrot short of the goal."""
        return (self.reference is None and self.goal is not None
                and not np.array_equal(self.target, self.goal))


class TargetSource(Protocol):
    """Where the MPC's target comes from (setpoints now, a trajectory later)."""

    def target_for(self, x: np.ndarray, stamp_ns: int) -> StepTarget:
        """The target for the step with state x (12,) stamped ``stamp_ns`` (ns)."""
        ...

    def new_episode(self) -> None:
        """Sim time went back (plant reset): forget per-episode state."""
        ...

    def clear(self) -> None:
        """Forget everything (lifecycle cleanup)."""
        ...


class SetpointTarget:
    """Target source of the setpoint interface: hold on start, carrot toward far goals.

    ``max_distance``: carrot radius (m, > 0). The goal is kept until replaced by
    :meth:`set_goal`; without one, the first state seen (per episode) is held.
    """

    def __init__(self, max_distance: float) -> None:
        self.max_distance = finite_float(max_distance, "max_setpoint_distance", strictly_positive=True)
        self.goal: np.ndarray | None = None
        self.hold: np.ndarray | None = None

    def set_goal(self, goal: Sequence[float]) -> None:
        """Fly to ``goal`` (4,) [x, y, z, yaw] (or (3,): yaw of the current goal/hold, else 0)."""
        g = np.asarray(goal, dtype=float)
        if g.shape == (3,):
            g = np.append(g, self.current_yaw())
        if g.shape != (4,) or not np.all(np.isfinite(g)):
            raise ValidationError(f"goal must be 3 or 4 finite numbers, got {g.tolist()}")
        self.goal = g

    def current_yaw(self) -> float:
        """Yaw (rad) of the goal, else of the hold pose, else 0."""
        ref = self.goal if self.goal is not None else self.hold
        return 0.0 if ref is None else float(ref[3])

    def target_for(self, x: np.ndarray, stamp_ns: int) -> StepTarget:
        """Carrot toward the goal, or hold of the first state (position, yaw) seen."""
        if self.goal is None:
            if self.hold is None:
                self.hold = np.append(np.asarray(x[0:3], dtype=float), float(x[5]))
            hx, hy, hz = self.hold[0:3].tolist()  # floats: per message
            px, py, pz = x[0:3].tolist() if isinstance(x, np.ndarray) else x[0:3]
            dist = math.sqrt((hx - px) ** 2 + (hy - py) ** 2 + (hz - pz) ** 2)
            return StepTarget(self.hold.copy(), None, "hold", dist)
        target, dist = carrot(self.goal, np.asarray(x[0:3], dtype=float), self.max_distance)
        return StepTarget(target, self.goal.copy(), "goal", dist)

    def new_episode(self) -> None:
        """A new episode holds its own first state (the goal, if any, is kept)."""
        self.hold = None

    def clear(self) -> None:
        """Forget goal and hold."""
        self.goal = None
        self.hold = None


class ProblemLog:
    """Active problems by condition (e.g. 'odometry', 'setpoint', 'solver'); the status shows
    the latest still active one, so ``last_problem`` clears when its condition clears."""

    def __init__(self) -> None:
        self._active: dict[str, str] = {}

    def set(self, condition: str, text: str) -> None:
        """Report ``text`` for ``condition``; a condition that is already active keeps its
        place (its text is updated), so a persisting one does not hide a newer one."""
        self._active[condition] = text

    def clear(self, condition: str) -> None:
        """The condition is over."""
        self._active.pop(condition, None)

    @property
    def last(self) -> str:
        """The most recent active problem, '' when none."""
        return next(reversed(self._active.values()), "")

    def __contains__(self, condition: str) -> bool:
        return condition in self._active
