# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Disturbance estimate for offset-free tracking (docs/maths.md §11): a Kalman filter on the
hover model augmented with a constant-in-expectation world-frame force d (N).

Augmented model, z = [X (12); d (3)] (Pannocchia & Rawlings 2003)::

    X_{k+1} = A X_k + B dU_k + E d_k,   E = [0; 0; (T/m) I_3; 0]   (d enters the velocity rows)
    d_{k+1} = d_k + w_k                                            (random walk)
    y_k     = X_k + v_k                                            (full state measured)

(A, B) is the MPC's hover model (eq. 7, same discretisation and heading); dU = U - Ue is the
input actually applied over the previous period. With the full state measured the augmented
pair is detectable (d is seen through the velocity rows), so the steady-state Kalman gain
exists: it is computed once per model from the filter DARE (scipy) and each step costs two
small matrix-vector products. A body torque is not estimated: the rate rows' offsets (inertia
mismatch) average out at hover, and a torque estimate would only slow the filter down.

Robustness: a non-finite measurement or input skips the update (the estimate is kept,
:attr:`DisturbanceEstimator.skipped` counts it); each component of d is clipped to
``+-EstimatorOptions.max_force`` after every update (default 5 N, ~30 % of the QBall 2's
weight: a wild measurement cannot run the estimate away, and the tilt that cancels it stays
within the angle limit); :meth:`reset` forgets everything (new episode).

Measured intervals (docs/maths.md §11.4): odometry may come at any rate, with jitter and gaps.
``update(..., interval=h)`` propagates the filter by the measured interval h between odometry
stamps instead of one period T: the model (A_h, B_h, E_h) is the same discretisation as the
MPC's at step h (exact for "zoh"; first-order for "euler", whose error vanishes as h -> 0), the
process noise is scaled by h/T (a random walk's variance grows linearly in time), and the gain
is the steady-state gain of that interval's filter. Models and gains are cached on a relative
grid of h (10 % steps, :data:`INTERVAL_GRID`), so a stream at a steady rate costs one DARE and a
jittery one a handful; h = T is the grid's centre and reproduces the fixed-period filter bit
for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from ..errors import ValidationError
from ..model.linearize import hover_jacobians, hover_model
from ..model.params import QuadParams
from ..infra.validation import finite_array, finite_float

#: Number of disturbance components (world-frame force x, y, z).
N_DIST = 3
#: Relative grid of the intervals whose steady-state gains are used (10 % steps around T): a gain
#: computed for an interval 5 % off is as good, and each grid point costs one DARE (~0.1 s).
INTERVAL_GRID = 0.1
#: Interval models kept per heading (exact intervals; a jittery stream cycles through them).
MAX_INTERVAL_MODELS = 256
_LOG_GRID = math.log1p(INTERVAL_GRID)  # the grid's step in log h (grid_interval, per message)


def _finite(a: np.ndarray) -> bool:
    """True when every entry of the float array a is finite (a finite sum means no inf or NaN;
    the sum may also overflow, then each entry is checked)."""
    return math.isfinite(sum(a.tolist())) or bool(np.isfinite(a).all())


@dataclass(frozen=True)
class EstimatorOptions:
    """Noise model of the disturbance Kalman filter (standard deviations; SI units).

    Process noise per step T: ``process_position`` (m), ``process_angle`` (rad),
    ``process_velocity`` (m/s), ``process_rate`` (rad/s) on the state (linear-model error),
    ``process_force`` (N) on the disturbance random walk (how fast d may change).
    Measurement noise: ``meas_position`` (m), ``meas_angle`` (rad), ``meas_velocity`` (m/s),
    ``meas_rate`` (rad/s). ``max_force``: bound on each |d_i| (N).

    Defaults: measurement noise at the level of the scenario generator's largest sensor noise
    (config/scenarios.yaml ``noise_max``); process noise small on positions and angles (the
    linear model integrates them exactly) and larger on velocities (drag, thrust and tilt
    nonlinearity); a force random walk of 0.2 N per step (d̂ settles in about 1 s). Chosen on
    40 generated train-split scenarios (paper-learned weights): 0.05 / 0.2 / 0.5 N gave
    67.5 / 70 / 72.5 % success, but 0.5 N tracks a clean circle worse (5.8 cm RMS, above the
    5 cm aimed for) and jitters more under sensor noise.
    """

    process_position: float = 1e-3
    process_angle: float = 1e-3
    process_velocity: float = 1e-2
    process_rate: float = 1e-2
    process_force: float = 0.2
    meas_position: float = 0.02
    meas_angle: float = 0.005
    meas_velocity: float = 0.05
    meas_rate: float = 0.02
    max_force: float = 5.0

    def __post_init__(self) -> None:
        for f in fields(self):
            finite_float(getattr(self, f.name), f"EstimatorOptions.{f.name}",
                         strictly_positive=True)

    def process_covariance(self) -> np.ndarray:
        """(15, 15) diagonal process noise covariance of [X; d]."""
        s = np.concatenate([np.repeat([self.process_position, self.process_angle,
                                       self.process_velocity, self.process_rate], 3),
                            np.full(N_DIST, self.process_force)])
        return np.diag(s**2)

    def measurement_covariance(self) -> np.ndarray:
        """(12, 12) diagonal measurement noise covariance of X."""
        s = np.repeat([self.meas_position, self.meas_angle, self.meas_velocity, self.meas_rate], 3)
        return np.diag(s**2)


def disturbance_matrix(params: QuadParams, dt: float, method: str = "euler") -> np.ndarray:
    """E (12, 3): how a world-frame force d (N), held over T, enters the discrete model.

    "euler" (eq. 7, docs/maths.md §11): E = [0; 0; (T/m) I_3; 0], d in the velocity rows only.
    "zoh": the exact zero-order-hold integral of the continuous input d/m (it also moves the
    position rows by ~T^2/2m), consistent with hover_model(method="zoh").
    """
    ec = np.zeros((12, N_DIST))
    ec[6:9, :] = np.eye(3) / params.m
    if method == "euler":
        return ec * dt
    if method != "zoh":
        raise ValidationError(f"method must be 'euler' or 'zoh', got {method!r}")
    ac, _ = hover_jacobians(params, 0.0)  # d does not reach the angle columns: yaw-free
    m = np.zeros((12 + N_DIST, 12 + N_DIST))
    m[:12, :12] = ac
    m[:12, 12:] = ec
    return expm(m * dt)[:12, 12:]


def augmented_model(a: np.ndarray, b: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Aa (15, 15), Ba (15, 4)) of z = [X; d]: X+ = A X + B dU + E d, d+ = d."""
    nx, nd = a.shape[0], e.shape[1]
    aa = np.eye(nx + nd)
    aa[:nx, :nx] = a
    aa[:nx, nx:] = e
    ba = np.vstack([b, np.zeros((nd, b.shape[1]))])
    return aa, ba


def steady_state_gain(aa: np.ndarray, qn: np.ndarray, rn: np.ndarray) -> np.ndarray:
    """Steady-state Kalman gain L (15, 12) of z+ = Aa z + w, y = [I 0] z + v (filter form).

    Solves the filter DARE P = Aa P Aa' - Aa P C'(C P C' + Rn)^-1 C P Aa' + Qn for the a-priori
    covariance P; L = P C' (C P C' + Rn)^-1 is the measurement-update gain. Raises ValueError
    (scipy) if the pair is not detectable.
    """
    nx = rn.shape[0]
    c = np.zeros((nx, aa.shape[0]))
    c[:, :nx] = np.eye(nx)
    p = solve_discrete_are(aa.T, c.T, qn, rn)
    p = 0.5 * (p + p.T)
    return p @ c.T @ np.linalg.inv(c @ p @ c.T + rn)


@dataclass(frozen=True)
class IntervalModel:
    """The augmented filter model for one interval h (s): A (12, 12), B (12, 4), E (12, 3),
    Aa (15, 15), Ba (15, 4) and the steady-state gain L (15, 12)."""

    h: float
    a: np.ndarray
    b: np.ndarray
    e: np.ndarray
    aa: np.ndarray
    ba: np.ndarray
    gain: np.ndarray


def grid_interval(h: float, dt: float) -> float:
    """The grid value of a measured interval h (s) around the period dt (s): dt (1 +
    INTERVAL_GRID)^k with the nearest integer k, exactly dt for k = 0."""
    k = round(math.log(h / dt) / _LOG_GRID)
    return dt if k == 0 else dt * (1.0 + INTERVAL_GRID) ** k


class DisturbanceEstimator:
    """Steady-state Kalman filter over [X; d] (module doc).

    params: the controller's model; dt: T (s, default params.dt); discretization: "euler" or
    "zoh" (as the MPC's); yaw: hover heading of the model (rad); options: noise model.
    Use: ``update(x_measured, u_applied)`` once per step, where u_applied is the input applied
    over the period that ended at this measurement (None at the first step); read
    :attr:`disturbance`.
    """

    def __init__(self, params: QuadParams = QuadParams(), dt: float | None = None,
                 discretization: str = "euler", yaw: float = 0.0,
                 options: EstimatorOptions = EstimatorOptions()) -> None:
        self.params = params
        self.dt = float(params.dt if dt is None else dt)
        self.discretization = discretization
        self.options = options
        self.ue = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
        self.e = disturbance_matrix(params, self.dt, discretization)
        self._eye = np.eye(12 + N_DIST)  # the identity of the augmented model (read only)
        self._yaw = math.nan
        self.set_yaw(yaw)
        self.reset()

    def set_yaw(self, yaw: float) -> None:
        """Relinearise at heading ``yaw`` (rad): new model and gain (no-op if unchanged)."""
        yaw = float(yaw)
        if yaw == self._yaw:
            return
        self._yaw = yaw
        self._models: dict[float, IntervalModel] = {}
        self._gains: dict[float, np.ndarray] = {}
        self._cont: tuple[np.ndarray, np.ndarray] | None = None
        nominal = self.model(self.dt)
        self.a, self.b = nominal.a, nominal.b
        self.aa, self.ba, self.gain = nominal.aa, nominal.ba, nominal.gain

    def model(self, h: float) -> IntervalModel:
        """The filter model for the interval h (s, > 0): the model discretised at h exactly,
        the gain of the nearest grid interval (:func:`grid_interval`: a gain 5 % off in h is
        as good, and a jittery stream then needs a handful of DAREs, not one per message).
        Both cached per heading; "euler" models are built from the continuous ones (linear in
        h: no matrix functions per message)."""
        found = self._models.get(h)
        if found is not None:
            return found
        if self.discretization == "euler" and h != self.dt:
            aac, bac = self._continuous()
            aa, ba = aac * h, bac * h  # eq. 7 at step h: I + Aac h (added in place, same sums)
            aa += self._eye
            a, b, e = aa[:12, :12], ba[:12], aa[:12, 12:]
        else:
            a, b = hover_model(self.params, h, self.discretization, self._yaw)
            e = self.e if h == self.dt else disturbance_matrix(self.params, h, self.discretization)
            aa, ba = augmented_model(a, b, e)
        built = IntervalModel(h, a, b, e, aa, ba, self._gain(grid_interval(h, self.dt), aa, h))
        if len(self._models) >= MAX_INTERVAL_MODELS:
            self._models.pop(next(iter(self._models)))
        self._models[h] = built
        return built

    def _continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """(Aac (15, 15), Bac (15, 4)): the continuous augmented model at the heading."""
        if self._cont is None:
            ac, bc = hover_jacobians(self.params, self._yaw)
            self._cont = augmented_model(ac, bc, disturbance_matrix(self.params, 1.0, "euler"))
            self._cont[0][12:, 12:] = 0.0  # d is constant: no identity block in continuous time
        return self._cont

    def _gain(self, hq: float, aa: np.ndarray, h: float) -> np.ndarray:
        """Steady-state gain (15, 12) of the filter at the grid interval hq (s); ``aa`` is the
        augmented model at h, used when h is the grid value itself."""
        found = self._gains.get(hq)
        if found is not None:
            return found
        if hq != h:
            a, b = hover_model(self.params, hq, self.discretization, self._yaw)
            aa, _ = augmented_model(a, b, disturbance_matrix(self.params, hq, self.discretization)
                                    if hq != self.dt else self.e)
        qn = self.options.process_covariance()
        # process noise is given per period T; a random walk's variance grows linearly in time
        gain = steady_state_gain(aa, qn if hq == self.dt else qn * (hq / self.dt),
                                 self.options.measurement_covariance())
        if len(self._gains) >= MAX_INTERVAL_MODELS:
            self._gains.pop(next(iter(self._gains)))
        self._gains[hq] = gain
        return gain

    def reset(self) -> None:
        """Forget the estimate (new episode): the next update starts from that measurement
        with d̂ = 0."""
        self._z: np.ndarray | None = None
        self._held = np.zeros(N_DIST)
        self.skipped = 0

    def restart(self) -> None:
        """Restart the state estimate from the next measurement but keep d̂ (after a gap in
        the odometry: the force has not changed because messages were lost)."""
        self._held = self.disturbance
        self._z = None

    @property
    def disturbance(self) -> np.ndarray:
        """(3,) current estimate d̂ (N, world frame); zeros before the first update."""
        return self._held.copy() if self._z is None else self._z[12:].copy()

    @property
    def state(self) -> np.ndarray | None:
        """(12,) filtered state estimate, or None before the first update."""
        return None if self._z is None else self._z[:12].copy()

    def update(self, x: np.ndarray, u_applied: np.ndarray | None,
               interval: float | None = None) -> np.ndarray:
        """One filter step with measurement x (12,) and the applied input u_applied (4,) (N,
        N, N, N m) held since the previous measurement, ``interval`` s ago (None: one period
        T); returns d̂ (3,).

        The first update (or one with u_applied None) initialises X̂ = x, keeping d̂. A
        non-finite x or u_applied skips the step (estimate kept, ``skipped`` += 1).
        Yaw errors are wrapped, so a measured heading jump of 2 pi is no innovation.
        interval 0: the same instant again (no update). Raises ValidationError for a wrong
        shape or a non-finite or negative interval.
        """
        x = np.asarray(x, dtype=float)
        if x.shape != (12,):
            raise ValidationError(f"x must have shape (12,), got {x.shape}")
        if not _finite(x):
            self.skipped += 1
            return self.disturbance
        if self._z is not None and interval is not None:
            if not (type(interval) is float and 0.0 <= interval < math.inf):  # per message: cheap
                interval = finite_float(interval, "interval", minimum=0.0)  # raises, or converts
            if interval == 0.0:  # the same instant again (a duplicate stamp solved again)
                return self.disturbance
        if self._z is None or u_applied is None:
            d = self.disturbance
            self._z = np.concatenate([x, d])
            return d.copy()
        u = np.asarray(u_applied, dtype=float)
        if u.shape != (4,):
            raise ValidationError(f"u_applied must have shape (4,), got {u.shape}")
        if not _finite(u):
            self.skipped += 1
            return self.disturbance
        z, gain = self._predict(self.dt if interval is None else interval, u - self.ue)
        innov = x - z[:12]
        innov[5] = (innov[5] + math.pi) % (2.0 * math.pi) - math.pi
        z = z + gain @ innov  # measurement update (steady-state gain of that interval)
        bound = self.options.max_force  # clip d̂ on floats (numpy's clip costs more for 3)
        dx, dy, dz = z[12:].tolist()
        z[12:] = (min(max(dx, -bound), bound), min(max(dy, -bound), bound),
                  min(max(dz, -bound), bound))
        self._z = z
        return z[12:].copy()

    def _predict(self, h: float, du: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """([X̂; d̂] (15,) predicted over the interval h (s) with du (4,) = u - Ue held, the
        gain (15, 12) of h's grid interval). At T, or with "zoh", the cached interval model;
        an "euler" interval other than T (a wall-clock stream: every h differs) predicts on
        the continuous model, z + h (Aac z + Bac du) (eq. 7 at step h, docs/maths.md §11.4),
        the same sums as that model without building it for one message."""
        if h == self.dt or self.discretization != "euler":
            m = self.model(h)
            return m.aa @ self._z + m.ba @ du, m.gain
        aac, bac = self._continuous()
        z = self._z + h * (aac @ self._z + bac @ du)
        gain = self._gains.get(grid_interval(h, self.dt))
        return z, (self.model(h).gain if gain is None else gain)

    def predict(self, x: np.ndarray, u_applied: np.ndarray, horizon: float) -> np.ndarray:
        """The state (12,) ``horizon`` s after the measurement x (12,), with u_applied (4,) held
        and the current d̂, on the linear model (latency compensation, docs/maths.md §11.4).
        ``horizon`` <= 0 returns x unchanged. Raises ValidationError for non-finite input."""
        x = finite_array(x, (12,), "x")
        u = finite_array(u_applied, (4,), "u_applied")
        horizon = finite_float(horizon, "horizon")
        if horizon <= 0.0:
            return x.copy()
        m = self.model(horizon)
        # hover model in absolute coordinates: X+ = A X + B dU + E d (the hover point is a
        # fixed point of the linear model: position and yaw enter A as integrators)
        return m.a @ x + m.b @ (u - self.ue) + m.e @ self.disturbance
