# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Messages of ``mpc_node`` (mpc_guidance): plan, markers and disturbance, built from a core
step; and the decoding of ``trajectory`` messages (:func:`trajectory_points`). The status
messages are :mod:`.mpc_status`'s.

The node builds the optional ones (perturbation, predicted path, markers) only while someone
subscribes (each costs ~0.1 ms per step).
"""
from __future__ import annotations

import array
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, Vector3Stamped
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA, Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from ..core.model import frames
from ..core.control.control_loop import StepResult
from ..core.errors import ValidationError
from ..core.control.mpc import MpcSolution
from ..core.control.trajectory import TimedPoints, yaw_from_quaternions
from .conversions import ns_to_stamp, stamp_to_ns


def perturbation_msg(g: np.ndarray) -> Float64MultiArray:
    """g_0..g_{N-1} (N, 4) -> Float64MultiArray with dims ``step`` (N) and ``input`` (4)."""
    n = g.shape[0]
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label="step", size=n, stride=n * 4),
        MultiArrayDimension(label="input", size=4, stride=4),
    ]
    msg.layout.data_offset = 0
    data = array.array("d")
    data.frombytes(np.ascontiguousarray(g, dtype=float).tobytes())
    msg.data = data
    return msg


class PathBuilder:
    """The predicted path X_1..X_N as nav_msgs/Path (stamps odom + k dt); one message reused."""

    def __init__(self, frame_id: str, dt_ns: int) -> None:
        self.frame_id, self.dt_ns = frame_id, dt_ns
        self._path: Path | None = None

    def build(self, sol: MpcSolution, ns: int) -> Path:
        """Fill the path for solution ``sol`` of the odometry stamped ``ns``."""
        if self._path is None or len(self._path.poses) != len(sol.predicted_states):
            self._path = Path()
            self._path.header.frame_id = self.frame_id
            self._path.poses = [PoseStamped() for _ in sol.predicted_states]
            for ps in self._path.poses:
                ps.header.frame_id = self.frame_id
        msg = self._path
        msg.header.stamp = ns_to_stamp(ns)
        for k, (ps, xk) in enumerate(zip(msg.poses, sol.predicted_states.tolist(), strict=True), start=1):
            sec, nsec = divmod(ns + k * self.dt_ns, 1_000_000_000)
            ps.header.stamp.sec, ps.header.stamp.nanosec = sec, nsec
            p = ps.pose.position
            p.x, p.y, p.z = xk[0], xk[1], xk[2]
            o = ps.pose.orientation
            o.x, o.y, o.z, o.w = frames.quaternion_tuple(xk[3], xk[4], xk[5])
        return msg


def publish_optional(pubs: Mapping[str, Any], enabled: Mapping[str, bool], result: StepResult,
                     sol: MpcSolution, path: PathBuilder, frame_id: str,
                     stamp: Callable[[], Time], ns: int) -> None:
    """Disturbance, perturbation, path and markers of ``sol`` (``result``'s plan) stamped
    ``stamp()`` (``ns`` in ns; a factory: no stamp object unless a message is built): each
    built only when ``enabled`` (the node's ``publish_*`` parameters, same keys as ``pubs``)
    and someone subscribes to its publisher."""
    def wanted(key: str) -> bool:
        return bool(enabled[key] and pubs[key].get_subscription_count())

    if wanted("disturbance"):
        pubs["disturbance"].publish(disturbance_msg(sol.disturbance, frame_id, stamp()))
    if wanted("perturbation"):
        pubs["perturbation"].publish(perturbation_msg(sol.g))
    if wanted("path"):
        pubs["path"].publish(path.build(sol, ns))
    if wanted("markers"):
        pubs["markers"].publish(markers_msg(result, frame_id, stamp()))


def disturbance_msg(d: np.ndarray, frame_id: str, stamp: Time) -> Vector3Stamped:
    """d̂ (3,) world-frame force (N) -> Vector3Stamped in ``frame_id`` with ``stamp``."""
    msg = Vector3Stamped()
    msg.header.frame_id, msg.header.stamp = frame_id, stamp
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in d)
    return msg


def _feed_forward(points: list[MultiDOFJointTrajectoryPoint], attr: str) -> np.ndarray | None:
    """(P, 3) linear parts of every point's first velocity / acceleration Twist, None when no
    point has one; ValidationError when only some points have one."""
    have = [len(getattr(pt, attr)) > 0 for pt in points]
    if not any(have):
        return None
    if not all(have):
        raise ValidationError(f"{attr} given for some points only")
    return np.array([[t.linear.x, t.linear.y, t.linear.z] for t in (getattr(pt, attr)[0] for pt in points)])


def trajectory_points(msg: MultiDOFJointTrajectory, current_yaw: float) -> TimedPoints:
    """trajectory_msgs/MultiDOFJointTrajectory (mav_msgs style: one joint, the vehicle) ->
    :class:`TimedPoints`: time_from_start (s), the first transform of each point (translation
    m, rotation -> yaw; a zero quaternion keeps ``current_yaw``), the linear parts of the first
    velocity / acceleration (world frame, optional). Values are checked by the target source;
    raises ValidationError for a point without a transform or partial feed-forward."""
    points = list(msg.points)
    if any(len(pt.transforms) == 0 for pt in points):
        raise ValidationError("every point needs a transform")
    tfs = [pt.transforms[0] for pt in points]
    return TimedPoints(
        times=np.array([pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9 for pt in points]),
        positions=np.array([[t.translation.x, t.translation.y, t.translation.z] for t in tfs]).reshape(-1, 3),
        yaws=yaw_from_quaternions(np.array([[t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w]
                                            for t in tfs]).reshape(-1, 4), current_yaw),
        velocities=_feed_forward(points, "velocities"),
        accelerations=_feed_forward(points, "accelerations"),
        stamp_ns=stamp_to_ns(msg.header.stamp), frame_id=msg.header.frame_id)


def _marker(ns: str, kind: int, frame_id: str, stamp: Time,
            rgba: tuple[float, float, float, float]) -> Marker:
    m = Marker(ns=ns, id=0, type=kind, action=Marker.ADD)
    m.header.frame_id, m.header.stamp = frame_id, stamp
    m.pose.orientation.w = 1.0
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    return m


def markers_msg(result: StepResult, frame_id: str, stamp: Time) -> MarkerArray:
    """Markers (ns ``target``: the goal or hold pose, sphere; ``carrot``: this step's target,
    sphere; ``horizon``: predicted positions, line strip) in ``frame_id``."""
    out = MarkerArray()
    tgt = result.target
    if tgt is None:
        return out
    goal = tgt.goal if tgt.goal is not None else tgt.target
    for name, pos, rgba in (("target", goal, (0.1, 0.8, 0.1, 0.9)),
                            ("carrot", tgt.target, (1.0, 0.5, 0.0, 0.9))):
        m = _marker(name, Marker.SPHERE, frame_id, stamp, rgba)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in pos[0:3])
        m.scale.x = m.scale.y = m.scale.z = 0.3
        out.markers.append(m)
    if result.solution is not None:
        m = _marker("horizon", Marker.LINE_STRIP, frame_id, stamp, (0.2, 0.4, 1.0, 0.9))
        m.scale.x = 0.05
        m.points = [Point(x=p[0], y=p[1], z=p[2]) for p in result.solution.predicted_states[:, 0:3].tolist()]
        out.markers.append(m)
    return out
