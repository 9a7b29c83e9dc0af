# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Steady-state targets and reference feed-forward for offset-free tracking (docs/maths.md §11).

At hover with heading psi the translational rows of the continuous hover model read
(hover Jacobians, eq. 7)::

    a = G [phi, theta, dU1]' + Acv v + d / m,    G = [Ac[6:9, 3], Ac[6:9, 4], Bc[6:9, 0]]

with a the acceleration (m/s^2), v the velocity (m/s), Acv = -Kd / m and d the world-frame
disturbance force (N). Solving for [phi, theta, dU1] gives:

- the **steady-state target** (a = v = 0): the tilt and thrust offset that cancel d̂, so that
  X_s = A X_s + B dU_s + E d̂ holds exactly (X_s: target position and yaw, tilt from d̂,
  velocities and rates zero; dU_s = [dU1, 0, 0, 0]). It is an equilibrium of the continuous
  model, hence of both the Euler (eq. 7) and the zero-order-hold discretisation;
- the **feed-forward** of a reference with velocities and accelerations: per step the tilt and
  thrust that produce the reference acceleration against drag and d̂.

Tilts are clipped to ``TILT_FRACTION`` x angle_max (documented bound: a demanding reference
or a large d̂ can then leave an offset, but never asks for a tilt beyond the limit).
"""
from __future__ import annotations

import numpy as np

from ..model.linearize import hover_jacobians
from ..model.params import QuadParams
from .reference import Reference

#: Largest reference tilt, as a fraction of Limits.angle_max.
TILT_FRACTION = 0.9


class FeedForward:
    """[phi, theta, dU1] from acceleration, velocity and disturbance at hover heading ``yaw``.

    params: the controller's model; yaw: rad. ``solve`` takes (..., 3) arrays.
    """

    def __init__(self, params: QuadParams = QuadParams(), yaw: float = 0.0) -> None:
        ac, bc = hover_jacobians(params, yaw)
        g = np.column_stack([ac[6:9, 3], ac[6:9, 4], bc[6:9, 0]])
        self.g_inv = np.linalg.inv(g)
        self.acv = ac[6:9, 6:9]
        self.inv_m = 1.0 / params.m
        self.tilt_max = TILT_FRACTION * params.limits.angle_max
        self.yaw = float(yaw)
        self._hold_rows = (-self.inv_m * self.g_inv).tolist()  # steady(): [phi, theta, dU1] per d

    def steady(self, d: np.ndarray) -> tuple[float, float, float]:
        """:meth:`solve` with no acceleration or velocity, on floats (one fixed target per step:
        three rows of three products, not a dozen array operations): (phi rad, theta rad, dU1
        N) holding against d (3,) N, tilts clipped."""
        d0, d1, d2 = d.tolist() if isinstance(d, np.ndarray) else d
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = self._hold_rows
        t = self.tilt_max
        phi, theta = a0 * d0 + a1 * d1 + a2 * d2, b0 * d0 + b1 * d1 + b2 * d2
        return min(max(phi, -t), t), min(max(theta, -t), t), c0 * d0 + c1 * d1 + c2 * d2

    def solve(self, acc: np.ndarray | None, vel: np.ndarray | None, d: np.ndarray) -> np.ndarray:
        """(..., 3) [phi (rad), theta (rad), dU1 (N)] with tilts clipped (module doc).

        acc, vel: (..., 3) or None (zero); d: (3,) N.
        """
        rhs = -self.inv_m * np.asarray(d, dtype=float)
        if acc is not None:
            rhs = rhs + acc
        if vel is not None:
            rhs = rhs - vel @ self.acv.T
        y = np.asarray(rhs) @ self.g_inv.T
        t = self.tilt_max
        if y.ndim == 1:  # one target (every fixed-target step): the clip on floats, same values
            phi, theta = y[0:2].tolist()
            y[0:2] = (min(max(phi, -t), t), min(max(theta, -t), t))
        else:
            y[..., 0:2] = np.clip(y[..., 0:2], -t, t)
        return y


def steady_state_target(target: np.ndarray, d: np.ndarray, ff: FeedForward) -> tuple[np.ndarray, np.ndarray]:
    """(X_s (12,), dU_s (4,)) holding ``target`` (4,) [x, y, z, yaw] with d (3,) N acting.

    X_s = A X_s + B dU_s + E d (docs/maths.md §11): position and yaw of the target, tilt
    cancelling d, velocities and rates zero; dU_s = [dU1, 0, 0, 0] (N) relative to
    Ue = [m g, 0, 0, 0].
    """
    return steady_state_arrays(target, *ff.steady(d))


def steady_state_arrays(target: np.ndarray, phi: float, theta: float,
                        du1: float) -> tuple[np.ndarray, np.ndarray]:
    """(X_s (12,), dU_s (4,)) of :func:`steady_state_target` from the steady tilt (phi, theta
    rad) and thrust offset dU1 (N) of :meth:`FeedForward.steady`."""
    x, y, z, yaw = target.tolist() if isinstance(target, np.ndarray) else target
    xs = np.array([x, y, z, phi, theta, yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    return xs, np.array([du1, 0.0, 0.0, 0.0])


def reference_states(ref: Reference, d: np.ndarray, ff: FeedForward) -> tuple[np.ndarray, np.ndarray]:
    """(R (N+1, 12), W (N, 4)): reference states X_ref,k and input offsets dU_ref,k.

    R: reference positions and yaw, reference velocities (zero if not given), tilts from the
    feed-forward of the reference acceleration (zero if not given), drag and d; rates zero.
    W[:, 0]: the feed-forward thrust offset, other inputs zero.
    """
    n1 = ref.positions.shape[0]
    y = ff.solve(ref.accelerations, ref.velocities, d)
    y = np.broadcast_to(y, (n1, 3))
    states = np.zeros((n1, 12))
    states[:, 0:3] = ref.positions
    states[:, 3:5] = y[:, 0:2]
    states[:, 5] = ref.yaw
    if ref.velocities is not None:
        states[:, 6:9] = ref.velocities
    inputs = np.zeros((n1 - 1, 4))
    inputs[:, 0] = y[:-1, 2]
    return states, inputs
