# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Trajectory following: timed points as a target source of the guidance (ROS-free).

:class:`TimedPoints` is what a trajectory_msgs/MultiDOFJointTrajectory carries once decoded
(``nodes/mpc_messages.trajectory_points``): point times relative to a start stamp, positions,
yaws and optional velocity / acceleration feed-forward (world frame).

:class:`GuidanceTarget` is the node's :class:`~.guidance.TargetSource`: the setpoint interface
(:class:`~.guidance.SetpointTarget`: hold on start, carrot toward far goals) plus trajectories.

- The newest of goal (setpoint / ``target`` parameter) and trajectory wins.
- Each step the MPC gets a :class:`~.reference.Reference` sampled at t = stamp - start (s) and
  the MPC's steps (:func:`~.reference.sample_points`): before the first point time the first
  point is held, a finished trajectory holds its last point (zero velocity / acceleration).
- Start: the header stamp (ns) in the node's clock; stamp 0 means "now": the trajectory starts
  at the next control step (the trajectory_msgs convention).
- Rejected (ValidationError with the reason; the previous goal or trajectory is kept): no
  points, non-finite values, times not strictly increasing, a frame other than the world frame,
  or "too far": the trajectory's position now (at the latest state seen) farther than
  ``max_distance`` from the vehicle. The carrot also applies while flying one: when the
  vehicle is more than ``max_distance`` from the reference's current point (fell behind), the
  step flies a carrot toward that point as a fixed target, like a far setpoint.
- A trajectory is kept across episodes (like a goal); its times stay relative to its start.

Yaw: the MPC relinearises when the heading of r_0 changes (a model build, ~6 ms here): a
trajectory with constant yaw costs nothing extra, one that turns rebuilds at each step it turns.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import frames
from ..errors import ValidationError
from .guidance import SetpointTarget, StepTarget
from .reference import Reference, sample_points
from ..infra.validation import finite_float, positive_int


@dataclass(frozen=True)
class TimedPoints:
    """Decoded trajectory: ``times`` (P,) s from ``stamp_ns``, ``positions`` (P, 3) m, ``yaws``
    (P,) rad (None entries not allowed: the decoder fills them), optional ``velocities`` /
    ``accelerations`` (P, 3) m/s, m/s^2, all world frame; ``frame_id`` of the message.
    ``stamp_ns``: start (ns, node clock); 0 = the next control step."""

    times: np.ndarray
    positions: np.ndarray
    yaws: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    stamp_ns: int = 0
    frame_id: str = ""


@dataclass
class _Active:
    points: TimedPoints
    start_ns: int | None  # None: starts at the next step


class GuidanceTarget(SetpointTarget):
    """Setpoints and trajectories (module doc). ``max_distance``: carrot radius (m); ``dt``: T
    (s); ``horizon``: N; ``world_frame``: the accepted frame ('' is accepted too)."""

    def __init__(self, max_distance: float, dt: float, horizon: int, world_frame: str = "world") -> None:
        super().__init__(max_distance)
        self.dt = finite_float(dt, "dt", strictly_positive=True)
        self.horizon = positive_int(horizon, "horizon")
        self.world_frame = world_frame
        self.trajectory: _Active | None = None
        self.accepted_trajectories = 0
        self._last: tuple[np.ndarray, int] | None = None  # latest (position, stamp) seen

    def set_goal(self, goal) -> None:
        """A goal (setpoint or parameter) replaces any trajectory (newest wins)."""
        super().set_goal(goal)
        self.trajectory = None

    def set_trajectory(self, points: TimedPoints) -> None:
        """Follow ``points`` from now on (newest wins; ``accepted_trajectories`` += 1). Raises
        ValidationError with the reason and keeps what was followed before."""
        self._check(points)
        start = int(points.stamp_ns) if points.stamp_ns else None
        self.trajectory = _Active(points, start)
        self.goal = None
        self.accepted_trajectories += 1

    def _check(self, p: TimedPoints) -> None:
        if p.frame_id not in ("", self.world_frame):
            raise ValidationError(f"frame '{p.frame_id}' is not '{self.world_frame}'")
        if len(np.reshape(p.times, -1)) == 0:
            raise ValidationError("a trajectory needs at least one point")
        if p.stamp_ns < 0:
            raise ValidationError(f"header stamp must not be negative, got {p.stamp_ns} ns")
        # shapes, finite values, strictly increasing times: the sampler's checks
        now = sample_points(p.times, p.positions, p.yaws, 0.0, self.dt, 1, p.velocities, p.accelerations)
        if self._last is None:
            return
        position, stamp = self._last
        t = 0.0 if not p.stamp_ns else (stamp - p.stamp_ns) * 1e-9
        here = now if t == 0.0 else self._sample(p, t)
        dist = float(np.linalg.norm(here.positions[0] - position))
        if dist > self.max_distance:
            raise ValidationError(f"too far: its point now is {dist:.2f} m from the vehicle "
                                  f"(> max_setpoint_distance {self.max_distance} m)")

    def _sample(self, p: TimedPoints, start: float) -> Reference:
        return sample_points(p.times, p.positions, p.yaws, start, self.dt, self.horizon,
                             p.velocities, p.accelerations)

    def current_yaw(self) -> float:
        """Yaw (rad) of the trajectory's last point, else of the goal / hold, else 0."""
        if self.trajectory is not None:
            return float(np.reshape(self.trajectory.points.yaws, -1)[-1])
        return super().current_yaw()

    def target_for(self, x: np.ndarray, stamp_ns: int) -> StepTarget:
        """The trajectory's reference at this step (mode 'trajectory'), or a carrot toward its
        current point when that is beyond reach (mode 'goal', clamped); else the setpoint
        behaviour."""
        position = np.array(x[0:3], dtype=float)  # a copy: the caller's x may change
        self._last = (position, int(stamp_ns))
        active = self.trajectory
        if active is None:
            return super().target_for(x, stamp_ns)
        if active.start_ns is None:
            active.start_ns = int(stamp_ns)
        ref = self._sample(active.points, (stamp_ns - active.start_ns) / 1e9)
        now = ref.target(0)
        dist = float(np.linalg.norm(now[0:3] - position))
        if dist > self.max_distance:  # fell behind: carrot toward the current point
            carrot = np.append(position + (now[0:3] - position) * (self.max_distance / dist), now[3])
            return StepTarget(carrot, now, "goal", dist)
        return StepTarget(now, now, "trajectory", dist, ref)

    def clear(self) -> None:
        """Forget goal, hold and trajectory."""
        super().clear()
        self.trajectory = None
        self._last = None

    @property
    def following(self) -> bool:
        """True while a trajectory is the target (finished ones hold their last point)."""
        return self.trajectory is not None


def yaw_from_quaternions(quaternions: np.ndarray, fallback: float) -> np.ndarray:
    """(P, 4) [x, y, z, w] -> (P,) yaw (rad, ZYX as :func:`~.frames.yaw_from_quaternion`); a
    zero quaternion gives ``fallback`` (the current yaw, as for setpoints); a non-finite one nan
    (then rejected by the sampler's checks)."""
    q = np.asarray(quaternions, dtype=float).reshape(-1, 4)
    out = np.empty(len(q))
    for i, qi in enumerate(q):
        norm = float(np.linalg.norm(qi))
        out[i] = (math.nan if not math.isfinite(norm) else float(fallback) if norm < 1e-9
                  else frames.yaw_from_quaternion(qi / norm))
    return out
