# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Frame conversions between the model state and REP-147 odometry (ROS-free, docs/maths.md §1).

The model state (``dynamics``) holds ZYX Euler angles eta = (phi, theta, psi) and their *rates*
eta_dot, and the world-frame (ENU) velocity xi_dot. REP-147 odometry carries the orientation as
a quaternion, and the twist in the body frame (``base_link``): body linear velocity
v_B = R^T xi_dot and body angular velocity omega_B = (p, q, r).

Conventions:

- R = R_EB(eta) = Rz(psi) Ry(theta) Rx(phi) maps body to world (the model's eq. 4 matrix).
- Quaternions are (x, y, z, w), the order of ``geometry_msgs/Quaternion`` fields and of
  ``scipy.spatial.transform.Rotation.as_quat``; they need not be unit (normalised here).
- Euler rates to body rates (ZYX): omega_B = W(phi, theta) eta_dot with::

      W = [[1,  0,         -sin(theta)          ],
           [0,  cos(phi),   sin(phi) cos(theta) ],
           [0, -sin(phi),   cos(phi) cos(theta) ]]

  W is singular at |theta| = pi/2 (gimbal lock); the inverse raises ValidationError there.

All functions work on plain floats internally (the per-message cost matters in the nodes);
inputs may be sequences or numpy arrays (:data:`Vector`), outputs are numpy arrays. Every
public function raises ValidationError (a ValueError) for a vector with the wrong number of
entries (the ``*_tuple`` / float versions do no checks and raise nothing of their own).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import ValidationError

#: |cos(theta)| below this counts as gimbal lock in :func:`body_rates_to_euler_rates`.
GIMBAL_EPS = 1e-9

#: A vector argument: a sequence of floats or a numpy array.
Vector = Sequence[float] | np.ndarray


def _vec(v: Vector, n: int, name: str) -> tuple[float, ...]:
    if type(v) in (list, tuple) and len(v) == n and all(type(e) is float for e in v):
        return tuple(v)  # fast path (the nodes' per-message calls): already n floats
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (n,):
        raise ValidationError(f"{name} must have {n} entries, got shape {np.shape(v)}")
    return tuple(a.tolist())


def euler_to_quaternion(euler: Vector) -> np.ndarray:
    """ZYX Euler angles (phi, theta, psi) in rad -> unit quaternion (x, y, z, w), (4,)."""
    return np.array(quaternion_tuple(*_vec(euler, 3, "euler")))


def quaternion_tuple(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Float version of :func:`euler_to_quaternion` (no checks): (x, y, z, w)."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def quaternion_to_euler(quat: Vector) -> np.ndarray:
    """Quaternion (x, y, z, w), any non-zero norm -> ZYX Euler (phi, theta, psi) in rad, (3,).

    phi, psi in [-pi, pi], theta in [-pi/2, pi/2]. Raises ValidationError for a zero or non-finite
    quaternion.
    """
    return np.array(_euler_tuple(*_vec(quat, 4, "quaternion")))


def _euler_tuple(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Float version of :func:`quaternion_to_euler` (ValidationError for a zero or non-finite
    quaternion): (phi, theta, psi)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(n) and n > 0.0):
        raise ValidationError(f"quaternion must be finite and non-zero, got {(x, y, z, w)}")
    x, y, z, w = x / n, y / n, z / n, w / n
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    theta = math.asin(max(-1.0, min(1.0, s)))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def rotation_matrix(euler: Vector) -> np.ndarray:
    """R_EB = Rz(psi) Ry(theta) Rx(phi), (3, 3): body-frame vectors -> world (ENU) frame."""
    return _rotation(*_vec(euler, 3, "euler"))


def _rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """Float version of :func:`rotation_matrix` (no checks), (3, 3)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cs, ss = math.cos(psi), math.sin(psi)
    # built flat and reshaped: numpy converts a flat list far faster than a nested one
    return np.array(
        [
            cs * ct, cs * st * sf - ss * cf, cs * st * cf + ss * sf,
            ss * ct, ss * st * sf + cs * cf, ss * st * cf - cs * sf,
            -st, ct * sf, ct * cf,
        ]
    ).reshape(3, 3)


def world_to_body_velocity(euler: Vector, v_world: Vector) -> np.ndarray:
    """World-frame velocity xi_dot (m/s, (3,)) -> body-frame velocity v_B = R^T xi_dot, (3,)."""
    return rotation_matrix(euler).T @ np.array(_vec(v_world, 3, "v_world"))


def body_to_world_velocity(euler: Vector, v_body: Vector) -> np.ndarray:
    """Body-frame velocity v_B (m/s, (3,)) -> world-frame velocity xi_dot = R v_B, (3,)."""
    return rotation_matrix(euler) @ np.array(_vec(v_body, 3, "v_body"))


def euler_rates_to_body_rates(euler: Vector, euler_rates: Vector) -> np.ndarray:
    """Euler rates (phid, thetad, psid) in rad/s -> body angular velocity (p, q, r), (3,)."""
    phi, theta, _ = _vec(euler, 3, "euler")
    return _body_rates(phi, theta, *_vec(euler_rates, 3, "euler_rates"))


def _body_rates(phi: float, theta: float, dphi: float, dtheta: float, dpsi: float) -> np.ndarray:
    """Float version of :func:`euler_rates_to_body_rates` (no checks), (3,)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return np.array(
        [
            dphi - st * dpsi,
            cf * dtheta + sf * ct * dpsi,
            -sf * dtheta + cf * ct * dpsi,
        ]
    )


def body_rates_to_euler_rates(euler: Vector, body_rates: Vector) -> np.ndarray:
    """Body angular velocity (p, q, r) in rad/s -> Euler rates (phid, thetad, psid), (3,).

    Raises ValidationError at gimbal lock (|cos(theta)| < GIMBAL_EPS).
    """
    phi, theta, _ = _vec(euler, 3, "euler")
    return _euler_rates(phi, theta, *_vec(body_rates, 3, "body_rates"))


def _euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> np.ndarray:
    """Float version of :func:`body_rates_to_euler_rates` (ValidationError at gimbal lock), (3,)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    if abs(ct) < GIMBAL_EPS:
        raise ValidationError(f"Euler rates are undefined at gimbal lock (theta = {theta})")
    dtheta = cf * q - sf * r
    dpsi = (sf * q + cf * r) / ct
    dphi = p + st * dpsi
    return np.array([dphi, dtheta, dpsi])


def state_to_odometry(x: Vector) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Model state (12,) -> (position (3,), quaternion (x, y, z, w), v_body (3,), omega_body (3,)).

    Position in m (world, ENU), v_body in m/s and omega_body in rad/s, both in the body frame
    (REP-147 twist).
    """
    f = state_to_odometry_floats([float(v) for v in _vec(x, 12, "x")])
    # the float expressions, not R.T @ v: a BLAS product may fuse multiply-adds on one CPU
    # and not on another, and the node's fast path must match this bit for bit everywhere
    return np.array(f[0:3]), np.array(f[3:7]), np.array(f[7:10]), np.array(f[10:13])


def state_to_odometry_floats(s: Sequence[float]) -> tuple[float, ...]:
    """:func:`state_to_odometry` on 12 floats, no checks: the 13 floats (position (3),
    quaternion (x, y, z, w), v_body (3), omega_body (3)), the one implementation of both
    (the array version calls it).
    """
    phi, theta, psi = s[3], s[4], s[5]
    vx, vy, vz = s[6], s[7], s[8]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cs, ss = math.cos(psi), math.sin(psi)
    dphi, dtheta, dpsi = s[9], s[10], s[11]
    return (
        s[0], s[1], s[2],
        *quaternion_tuple(phi, theta, psi),
        cs * ct * vx + ss * ct * vy + -st * vz,  # v_B = R^T xi_dot (columns of _rotation)
        (cs * st * sf - ss * cf) * vx + (ss * st * sf + cs * cf) * vy + ct * sf * vz,
        (cs * st * cf + ss * sf) * vx + (ss * st * cf - cs * sf) * vy + ct * cf * vz,
        dphi - st * dpsi,  # omega_B (_body_rates)
        cf * dtheta + sf * ct * dpsi,
        -sf * dtheta + cf * ct * dpsi,
    )


def odometry_to_state(
    position: Vector,
    quaternion: Vector,
    v_body: Vector,
    omega_body: Vector,
) -> np.ndarray:
    """Inverse of :func:`state_to_odometry`: REP-147 pose and body twist -> model state (12,).

    The yaw comes back in [-pi, pi] (the MPC wraps the yaw error anyway). Raises ValidationError on a
    zero/non-finite quaternion or at gimbal lock.
    """
    return state_from_odometry_floats(*_vec(position, 3, "position"), *_vec(quaternion, 4, "quaternion"),
                                      *_vec(v_body, 3, "v_body"), *_vec(omega_body, 3, "omega_body"))


def state_from_odometry_floats(px: float, py: float, pz: float, qx: float, qy: float, qz: float,
                               qw: float, vx: float, vy: float, vz: float, p: float, q: float,
                               r: float) -> np.ndarray:
    """:func:`odometry_to_state` on the 13 numbers (position, quaternion xyzw, body velocity,
    body rate), unchecked in number (the nodes' per-message path, whose fields are decoded
    floats); the inverse of :func:`state_to_odometry_floats`. Raises ValidationError as
    :func:`odometry_to_state` does."""
    phi, theta, psi = _euler_tuple(qx, qy, qz, qw)
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cs, ss = math.cos(psi), math.sin(psi)
    if abs(ct) < GIMBAL_EPS:
        raise ValidationError(f"Euler rates are undefined at gimbal lock (theta = {theta})")
    # plain float expressions (the per-message path of the nodes), not _rotation(...) @ v_B:
    # xi_dot = R v_B row by row, the Euler rates as _euler_rates
    dpsi = (sf * q + cf * r) / ct
    return np.array([
        px, py, pz, phi, theta, psi,
        cs * ct * vx + (cs * st * sf - ss * cf) * vy + (cs * st * cf + ss * sf) * vz,
        ss * ct * vx + (ss * st * sf + cs * cf) * vy + (ss * st * cf - cs * sf) * vz,
        -st * vx + ct * sf * vy + ct * cf * vz,
        p + st * dpsi, cf * q - sf * r, dpsi,
    ])


def yaw_from_quaternion(quat: Vector) -> float:
    """Heading psi (rad, ZYX yaw) of a quaternion (x, y, z, w)."""
    return float(quaternion_to_euler(quat)[2])
