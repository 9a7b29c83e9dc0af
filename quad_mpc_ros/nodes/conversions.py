# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Messages <-> core arrays: stamps, odometry, wrench (the only place the nodes decode them).

- Stamps: ``builtin_interfaces/Time`` <-> integer nanoseconds (lockstep stamps are k * dt
  exactly, so they are compared as integers).
- State x (12,) <-> ``nav_msgs/Odometry`` (REP-147: pose of the body in the world frame, twist
  in the body frame; :mod:`quad_mpc_ros.core.model.frames`, docs/maths.md §1).
- U (4,) <-> ``geometry_msgs/WrenchStamped`` (body frame: ``force.z = U1``, ``torque.x = l U2``,
  ``torque.y = l U3``, ``torque.z = U4``).
- Serialised odometry (a raw subscription's bytes) -> :class:`OdometryFields`
  (:func:`decode_odometry`): the fields the MPC reads, straight from the CDR bytes, without
  building the message (its Python objects and two 36-double covariance arrays cost ~0.2 ms
  per message, the largest part of the MPC node's per-message work).

The writers refill one reused message per step with the same floats, bit for bit, as the
message-building functions: the lockstep cost depends on it.
"""
from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message

from ..core.errors import ValidationError
from ..core.model import frames

NS_PER_S = 1_000_000_000


# ---- time ---------------------------------------------------------------------------------
def stamp_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds (>= 0) -> builtin_interfaces/Time."""
    sec, nsec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nsec)


def seconds_to_ns(seconds: float) -> int:
    """Seconds -> integer nanoseconds, rounded (so k * dt stamps are exact integers)."""
    return int(round(seconds * 1e9))


def not_before(now: Time, last: Time | None) -> Time:
    """``now`` unless ``last`` is later (a stamp for a status: never before the last data)."""
    return last if last is not None and stamp_to_ns(last) > stamp_to_ns(now) else now


# ---- odometry -----------------------------------------------------------------------------
def state_to_odometry(
    x: np.ndarray | Sequence[float], stamp: Time, frame_id: str = "world", child_frame_id: str = "base_link"
) -> Odometry:
    """Model state (12,) -> nav_msgs/Odometry (REP-147; twist in the body frame).

    Non-finite states are published as they are (the plant's truth); receivers must check.
    """
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    xs = np.asarray(x, dtype=float)
    if np.all(np.isfinite(xs)):
        pos, quat, v_b, w_b = frames.state_to_odometry(xs)
    else:  # keep NaN/inf visible instead of failing in the conversion
        pos, quat, v_b, w_b = xs[0:3], np.array([math.nan] * 4), xs[6:9], xs[9:12]
    p = msg.pose.pose
    p.position.x, p.position.y, p.position.z = (float(v) for v in pos)
    o = p.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in quat)
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = (float(v) for v in v_b)
    t.angular.x, t.angular.y, t.angular.z = (float(v) for v in w_b)
    return msg


class OdometryWriter:
    """One reused nav_msgs/Odometry refilled from a state given as 12 floats (publish
    serialises at once, so the message may be refilled right after): the fields of
    :func:`state_to_odometry`, bitwise, without building a message (two 36-double covariance
    arrays) and numpy arrays per step."""

    def __init__(self, frame_id: str = "world", child_frame_id: str = "base_link") -> None:
        self.msg = Odometry()
        self.msg.header.frame_id = frame_id
        self.msg.child_frame_id = child_frame_id
        p, t = self.msg.pose.pose, self.msg.twist.twist
        self._parts = (p.position, p.orientation, t.linear, t.angular)

    def fill(self, s: Sequence[float], stamp: Time) -> Odometry:
        """The reused message for state s (12 floats) stamped ``stamp``. Non-finite states are
        written as they are (NaN quaternion, world velocity), as :func:`state_to_odometry`."""
        if math.isfinite(sum(s)) or all(math.isfinite(v) for v in s):
            v = frames.state_to_odometry_floats(s)
        else:
            v = (s[0], s[1], s[2], math.nan, math.nan, math.nan, math.nan, *s[6:12])
        pos, quat, lin, ang = self._parts
        self.msg.header.stamp = stamp
        pos.x, pos.y, pos.z = float(v[0]), float(v[1]), float(v[2])
        quat.x, quat.y, quat.z, quat.w = float(v[3]), float(v[4]), float(v[5]), float(v[6])
        lin.x, lin.y, lin.z = float(v[7]), float(v[8]), float(v[9])
        ang.x, ang.y, ang.z = float(v[10]), float(v[11]), float(v[12])
        return self.msg


def odometry_arrays(msg: Odometry) -> tuple[list[float], list[float], list[float], list[float]]:
    """(position, quaternion xyzw, body linear velocity, body angular velocity) lists."""
    p = msg.pose.pose.position
    o = msg.pose.pose.orientation
    v = msg.twist.twist.linear
    w = msg.twist.twist.angular
    return [p.x, p.y, p.z], [o.x, o.y, o.z, o.w], [v.x, v.y, v.z], [w.x, w.y, w.z]


def odometry_input(msg: Odometry, quaternion_tolerance: float = 0.1
                   ) -> tuple[np.ndarray, list[float], list[float]]:
    """nav_msgs/Odometry -> (state x (12,), body velocity (3,) m/s, body rate (3,) rad/s): what
    a control step takes, decoded once. Raises ValidationError with the reason if unusable.

    Unusable: a non-finite field, a quaternion whose norm differs from 1 by more than
    ``quaternion_tolerance`` (it is normalised otherwise), or an attitude at gimbal lock.
    """
    pos, quat, v_b, w_b = odometry_arrays(msg)
    return state_input(pos, quat, v_b, w_b, quaternion_tolerance)[0], v_b, w_b


def state_input(pos: Sequence[float], quat: Sequence[float], v_b: Sequence[float], w_b: Sequence[float],
                quaternion_tolerance: float = 0.1) -> tuple[np.ndarray, Sequence[float], Sequence[float]]:
    """Odometry fields (position m, quaternion xyzw, body velocity m/s, body rate rad/s) -> (x
    (12,), v_b, w_b), checked as :func:`odometry_input` says (ValidationError if unusable)."""
    values = (*pos, *quat, *v_b, *w_b)
    if len(values) != 13 or len(pos) != 3 or len(quat) != 4 or len(v_b) != 3:  # it names the part
        return frames.odometry_to_state(pos, quat, v_b, w_b), v_b, w_b
    # a finite sum means finite values (a NaN or inf makes it NaN or inf); it may also overflow
    if not math.isfinite(sum(values)) and not all(math.isfinite(v) for v in values):
        raise ValidationError("odometry has non-finite values")
    qx, qy, qz, qw = quat
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if abs(norm - 1.0) > quaternion_tolerance:
        raise ValidationError(f"odometry quaternion norm {norm:.3g} is not 1")
    return frames.state_from_odometry_floats(*values), v_b, w_b


def odometry_to_state(msg: Odometry, quaternion_tolerance: float = 0.1) -> np.ndarray:
    """nav_msgs/Odometry -> model state (12,); ValidationError if unusable (:func:`odometry_input`)."""
    return odometry_input(msg, quaternion_tolerance)[0]


def odometry_frame_mismatch(msg: Odometry | OdometryFields, world_frame: str, body_frame: str) -> str | None:
    """A WARN text when the odometry's frame ids are not ``world_frame`` -> ``body_frame``."""
    got = ((msg.frame_id, msg.child_frame_id) if isinstance(msg, OdometryFields)
           else (msg.header.frame_id, msg.child_frame_id))
    if got == (world_frame, body_frame):
        return None
    return (f"odometry frames '{got[0]}' -> '{got[1]}' are not world_frame '{world_frame}' -> "
            f"body_frame '{body_frame}' (set these parameters; no tf here): used as they are")


# ---- serialised odometry ------------------------------------------------------------------
class OdometryFields(NamedTuple):
    """What the MPC reads of one nav_msgs/Odometry: the stamp (``sec``, ``nanosec``), the frame
    ids, the pose (``position`` m, ``orientation`` quaternion xyzw) and the body twist
    (``linear`` m/s, ``angular`` rad/s), as floats."""

    sec: int
    nanosec: int
    frame_id: str
    child_frame_id: str
    position: tuple[float, ...]
    orientation: tuple[float, ...]
    linear: tuple[float, ...]
    angular: tuple[float, ...]

    @property
    def stamp(self) -> Time:
        """A new builtin_interfaces/Time of the stamp."""
        return self.make_stamp()

    def make_stamp(self) -> Time:
        """:attr:`stamp`, as a factory: a message object costs tens of µs on a thread that has
        just woken up, so the node builds one only for a message that carries it."""
        return Time(sec=self.sec, nanosec=self.nanosec)

    @property
    def stamp_ns(self) -> int:
        """The stamp in integer nanoseconds (:func:`stamp_to_ns`)."""
        return self.sec * NS_PER_S + self.nanosec


def odometry_fields(msg: Odometry) -> OdometryFields:
    """The :class:`OdometryFields` of a message object."""
    pos, quat, v_b, w_b = odometry_arrays(msg)
    s = msg.header.stamp
    return OdometryFields(int(s.sec), int(s.nanosec), msg.header.frame_id, msg.child_frame_id,
                          tuple(pos), tuple(quat), tuple(v_b), tuple(w_b))


#: Plain CDR (XCDR1) encapsulations, the first two bytes of a serialised message -> struct byte
#: order: big and little endian (ROS 2's Fast DDS writes the latter). Others are decoded by rclpy.
_CDR_ORDERS = {b"\x00\x00": ">", b"\x00\x01": "<"}
#: Per byte order: the stamp and the frame id's length, a string length, pose (7 doubles), twist (6).
_CDR_STRUCTS = {order: (struct.Struct(order + "iII"), struct.Struct(order + "I"),
                        struct.Struct(order + "7d"), struct.Struct(order + "6d"))
                for order in _CDR_ORDERS.values()}
_COVARIANCE_BYTES = 36 * 8  # float64[36] of PoseWithCovariance / TwistWithCovariance
_DOUBLES_BYTES = (7 + 6) * 8 + 2 * _COVARIANCE_BYTES  # pose, twist and their covariances


def decode_odometry(data: bytes) -> OdometryFields:
    """A serialised nav_msgs/Odometry (a raw subscription's bytes) -> :class:`OdometryFields`,
    the same floats as the deserialised message. Plain CDR is read in place: a 4-byte
    encapsulation header, then stamp, frame_id, child_frame_id (uint32 length with the NUL,
    the bytes), the pose and twist doubles (8-byte aligned from the end of the header), the
    covariances skipped; any other encapsulation goes through rclpy's deserialisation. Raises
    ValidationError for bytes that do not decode."""
    order = _CDR_ORDERS.get(data[0:2])
    try:
        if order is None:
            return odometry_fields(deserialize_message(data, Odometry))
        head, length, pose, twist = _CDR_STRUCTS[order]
        sec, nanosec, n = head.unpack_from(data, 4)
        frame_id, at = _cdr_string(data, 16, n)
        at += -(at - 4) % 4  # lengths are 4-byte aligned
        child, at = _cdr_string(data, at + 4, length.unpack_from(data, at)[0])
        at += -(at - 4) % 8  # doubles are 8-byte aligned
        if len(data) < at + _DOUBLES_BYTES:
            raise ValidationError(f"{len(data)} bytes, {at + _DOUBLES_BYTES} expected")
        p = pose.unpack_from(data, at)
        t = twist.unpack_from(data, at + 7 * 8 + _COVARIANCE_BYTES)
    except (struct.error, UnicodeDecodeError, RuntimeError, ValueError) as exc:  # rclpy: RuntimeError
        raise ValidationError(f"odometry message does not decode: {exc}") from exc
    return OdometryFields(sec, nanosec, frame_id, child, p[0:3], p[3:7], t[0:3], t[3:6])


def _cdr_string(data: bytes, at: int, n: int) -> tuple[str, int]:
    """The CDR string of ``n`` bytes (its NUL included) at ``at`` and the offset after it."""
    end = at + n
    if end > len(data) or (n and data[end - 1] != 0):
        raise ValidationError("a string runs past its end")
    return data[at:end - 1].decode() if n else "", end


# ---- wrench -------------------------------------------------------------------------------
def u_to_wrench(
    u: Sequence[float], arm_length: float, stamp: Time, frame_id: str = "base_link"
) -> WrenchStamped:
    """U (4,) [U1 (N), U2 (N), U3 (N), U4 (N m)] -> body-frame geometry_msgs/WrenchStamped."""
    return WrenchWriter(arm_length, frame_id).fill(u, stamp)


class WrenchWriter:
    """One reused geometry_msgs/WrenchStamped refilled with U: a command per step without
    building a message; or (:meth:`serialize`) the same message as CDR bytes for a publisher
    (no Python -> C message conversion per step)."""

    def __init__(self, arm_length: float, frame_id: str = "base_link") -> None:
        self.arm_length = arm_length
        self.msg = WrenchStamped()
        self.msg.header.frame_id = frame_id
        name = frame_id.encode() + b"\x00"
        # little-endian plain CDR: encapsulation, stamp, frame_id (length with the NUL), zero
        # padding to the 8-byte alignment of the doubles (counted from the end of the
        # encapsulation), force and torque
        pad = -(12 + len(name)) % 8
        self._cdr = struct.Struct(f"<4siII{len(name)}s{pad}x6d")
        self._name = name

    def fill(self, u: np.ndarray | Sequence[float], stamp: Time) -> WrenchStamped:
        """The reused message for U (4,) [U1 (N), U2 (N), U3 (N), U4 (N m)] stamped ``stamp``."""
        msg, w = self.msg, self.msg.wrench
        msg.header.stamp = stamp
        w.force.z = float(u[0])
        w.torque.x = float(self.arm_length * u[1])
        w.torque.y = float(self.arm_length * u[2])
        w.torque.z = float(u[3])
        return msg

    def serialize(self, u: np.ndarray | Sequence[float], sec: int, nanosec: int) -> bytes:
        """The serialised WrenchStamped (what rclpy's ``serialize_message`` gives) of
        :meth:`fill` for U (4,) stamped (``sec``, ``nanosec``): the same floats, bit for bit."""
        return self._cdr.pack(b"\x00\x01\x00\x00", sec, nanosec, len(self._name), self._name,
                              0.0, 0.0, float(u[0]), float(self.arm_length * u[1]),
                              float(self.arm_length * u[2]), float(u[3]))


def wrench_to_u(msg: WrenchStamped, arm_length: float) -> np.ndarray:
    """Body-frame geometry_msgs/WrenchStamped -> U (4,); force.x/.y are not actuated (ignored)."""
    w = msg.wrench
    return np.array(
        [w.force.z, w.torque.x / arm_length, w.torque.y / arm_length, w.torque.z], dtype=float
    )
