# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Nonlinear quadcopter model (paper eqs. 3-5, docs/maths.md §1 and §3).

State ``x`` (12,), SI units: [x, y, z, phi, theta, psi, xd, yd, zd, phid, thetad, psid]
(ENU position, ZYX Euler angles, their rates). Input ``u`` (4,): [U1 (N), U2 (N), U3 (N), U4 (N m)].

The integrator works on Python floats rather than small numpy arrays: for a 12-state model the
per-call overhead of numpy dominates, and the plant step must not be the episode's bottleneck.
:class:`Plant` optionally models more than eqs. 4-5 (rotor limits, motor lag, rotor drag, wind
velocity, sensor noise and delay: :mod:`~quad_mpc_ros.core.model.fidelity`); without those
options it runs this module's integrator unchanged.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import ValidationError
from ..infra.validation import finite_float
from .fidelity import Actuators, Observer, PlantOptions, fidelity_rk4
from .params import QuadParams

N_STATE = 12
N_INPUT = 4


def _deriv(
    s: list[float],
    u: tuple[float, float, float, float],
    p: QuadParams,
    f_ext: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> list[float]:
    """f(x, u) on plain floats; ``s`` and the result are length-12 lists.

    ``f_ext`` is an external world-frame force (N), e.g. wind; zero in the paper's model.
    """
    phi, theta, psi = s[3], s[4], s[5]
    xd, yd, zd, phid, thetad, psid = s[6], s[7], s[8], s[9], s[10], s[11]
    u1, u2, u3, u4 = u
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    a = u1 / p.m
    kdx, kdy, kdz = p.kd
    # eq. 4: R_EB(eta) [0, 0, U1/m] - [0, 0, g] - (Kd/m) xi_dot, R_EB = Rz(psi) Ry(theta) Rx(phi)
    xdd = a * (cpsi * sth * cphi + spsi * sphi) - kdx / p.m * xd + f_ext[0] / p.m
    ydd = a * (spsi * sth * cphi - cpsi * sphi) - kdy / p.m * yd + f_ext[1] / p.m
    zdd = a * (cth * cphi) - p.g - kdz / p.m * zd + f_ext[2] / p.m
    # eq. 5
    phidd = (p.iy - p.iz) * thetad * psid / p.ix + u2 * p.l / p.ix
    thetadd = (p.iz - p.ix) * phid * psid / p.iy + u3 * p.l / p.iy
    psidd = (p.ix - p.iy) * phid * thetad / p.iz + u4 / p.iz
    return [xd, yd, zd, phid, thetad, psid, xdd, ydd, zdd, phidd, thetadd, psidd]


def _check(x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    if x.shape != (N_STATE,):
        raise ValidationError(f"x must have shape (12,), got {x.shape}")
    if u.shape != (N_INPUT,):
        raise ValidationError(f"u must have shape (4,), got {u.shape}")
    return x, u


def _force(f_ext: np.ndarray | tuple[float, ...] | None, what: str = "f_ext must be a finite (3,) force in N"
           ) -> tuple[float, float, float]:
    if f_ext is None:
        return (0.0, 0.0, 0.0)
    f = np.asarray(f_ext, dtype=float)
    if f.shape != (3,) or not np.all(np.isfinite(f)):
        raise ValidationError(f"{what}, got {f_ext!r}")
    return tuple(f.tolist())


def state_derivative(
    x: np.ndarray, u: np.ndarray, p: QuadParams = QuadParams(), f_ext: np.ndarray | None = None
) -> np.ndarray:
    """Continuous-time dynamics X_dot = f(X, U) (eqs. 4-5).

    x: (12,) state, SI units; u: (4,) input [U1, U2, U3, U4]; f_ext: optional (3,) external
    world-frame force (N), zero in the paper. Returns the (12,) time derivative.
    """
    x, u = _check(x, u)
    return np.array(_deriv(x.tolist(), tuple(u.tolist()), p, _force(f_ext)))


def step(
    x: np.ndarray,
    u: np.ndarray,
    p: QuadParams = QuadParams(),
    dt: float | None = None,
    substeps: int = 4,
    f_ext: np.ndarray | None = None,
) -> np.ndarray:
    """Integrate the nonlinear plant over ``dt`` seconds with ``u`` held constant (zero-order hold).

    Fixed-step classical RK4 with ``substeps`` equal sub-steps (docs/maths.md §3).
    x: (12,) state; u: (4,) input; dt: step length (s), default ``p.dt``; f_ext: optional (3,)
    external world-frame force (N), held over the step. Returns the (12,) state.
    Non-finite values propagate (the caller decides what divergence means).
    Raises ValidationError (a ValueError) on bad shapes, a non-positive ``dt`` or ``substeps``,
    or a bad ``f_ext``.
    """
    x, u = _check(x, u)
    if dt is None:
        dt = p.dt
    if not (math.isfinite(dt) and dt > 0):
        raise ValidationError(f"dt must be finite and > 0, got {dt!r}")
    if int(substeps) != substeps or substeps < 1:
        raise ValidationError(f"substeps must be a positive integer, got {substeps!r}")
    h = dt / substeps
    fe = _force(f_ext)
    return np.array(_rk4(x.tolist(), u.tolist(), p, fe, h, int(substeps)))


def step_floats(
    s: list[float],
    u: list[float] | tuple[float, ...],
    p: QuadParams,
    dt: float,
    substeps: int = 4,
    f_ext: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> list[float]:
    """:func:`step` on plain floats, for trusted loops that keep the state as floats between
    steps (no validation, no numpy): bitwise the same result as ``step`` for the same values.

    s: 12 floats (state); u: 4 floats (input); dt (s) > 0; substeps >= 1; f_ext: 3 floats (N).
    Returns a new list of 12 floats. The caller guarantees the shapes and values.
    """
    return _rk4(s, u, p, f_ext, dt / substeps, substeps)


class Plant:
    """The nonlinear plant with its state kept as 12 Python floats between steps.

    For loops that step the plant many times (episodes, the ROS plant): no array is built per
    step unless :attr:`state` is read. Bitwise the same trajectory as repeated :func:`step`.
    params: model; dt: step (s, default ``params.dt``); substeps: RK4 sub-steps per step;
    x0: (12,) initial state (default zeros); options: plant fidelity beyond eqs. 4-5
    (:class:`~quad_mpc_ros.core.model.fidelity.PlantOptions`: rotor limits, motor lag, rotor
    drag, wind velocity, sensor noise and delay). Without options, or with inactive ones, the
    plant is the paper's, bit for bit. Raises ValidationError on bad arguments.
    """

    def __init__(self, params: QuadParams = QuadParams(), dt: float | None = None,
                 substeps: int = 4, x0: np.ndarray | None = None,
                 options: PlantOptions | None = None) -> None:
        dt = params.dt if dt is None else dt
        if not (math.isfinite(dt) and dt > 0):
            raise ValidationError(f"dt must be finite and > 0, got {dt!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValidationError(f"substeps must be a positive integer, got {substeps!r}")
        self.params, self.dt, self.substeps = params, float(dt), int(substeps)
        self.options = PlantOptions() if options is None else options
        self._h = self.dt / self.substeps
        self._act: Actuators | None = (
            Actuators(params, self.options) if self.options.dynamics_active else None)
        self._observer = Observer(self.options.sensor) if self.options.sensor.active else None
        self.floats: list[float] = [0.0] * N_STATE
        self.reset(np.zeros(N_STATE) if x0 is None else x0)

    def reset(self, x: np.ndarray, rotor_thrusts: np.ndarray | None = None) -> None:
        """Set the state to x (12,); the rotor thrusts (motor lag) to ``rotor_thrusts`` (4,) (N),
        default: a torque-free hover; the sensor's delay line to x (noise reseeded).
        Raises ValidationError on a bad shape."""
        x = np.asarray(x, dtype=float)
        if x.shape != (N_STATE,):
            raise ValidationError(f"x must have shape (12,), got {x.shape}")
        self.floats = x.tolist()
        if self._act is not None:
            f = self._act.hover_thrusts() if rotor_thrusts is None else rotor_thrusts
            self._act.thrusts = [float(v) for v in np.asarray(f, dtype=float).reshape(4)]
        if self._observer is not None:
            self._observer.reset(self.floats)

    @property
    def state(self) -> np.ndarray:
        """(12,) current state (a new array)."""
        return np.array(self.floats)

    @property
    def rotor_thrusts(self) -> np.ndarray | None:
        """(4,) current rotor thrusts (N) when the plant models its actuators, else None."""
        return None if self._act is None else np.array(self._act.thrusts)

    def observe(self) -> np.ndarray:
        """(12,) the state a controller sees: the true state, or delayed and noisy per the
        options' sensor model (a new array either way)."""
        return self.state if self._observer is None else self._observer.observe()

    def step(self, u, f_ext: np.ndarray | tuple[float, ...] | None = None,
             v_wind: np.ndarray | tuple[float, ...] | None = None) -> list[float]:
        """Advance one step with input u (4 floats or (4,) array) held; returns the new state
        as 12 floats (also kept in :attr:`floats`). f_ext: world force (N); v_wind: air
        velocity (m/s, world frame; the drag acts on the airspeed), both held over the step and
        added to the options' constant wind. Raises ValidationError on a bad shape."""
        return self._integrate(u, f_ext, v_wind, self._h, self.substeps)

    def advance(self, u, interval: float, f_ext: np.ndarray | tuple[float, ...] | None = None,
                v_wind: np.ndarray | tuple[float, ...] | None = None) -> list[float]:
        """Advance by ``interval`` s (> 0, any length) with u held, in RK4 sub-steps no longer
        than those of :meth:`step` (dt / substeps): ceil(interval / (dt / substeps)) equal ones.
        Arguments and result as :meth:`step`; the sensor's delay line gets one entry (its
        delay counts calls). Raises ValidationError on a bad shape or interval."""
        h = finite_float(interval, "interval", strictly_positive=True)
        n = max(1, math.ceil(h / self._h - 1e-9))  # an interval of dt: the substeps of step
        return self._integrate(u, f_ext, v_wind, h / n, n)

    def _integrate(self, u, f_ext, v_wind, h: float, n: int) -> list[float]:
        """``n`` RK4 sub-steps of ``h`` s with u held (arguments as :meth:`step`)."""
        if isinstance(u, np.ndarray):
            if u.shape != (N_INPUT,):
                raise ValidationError(f"u must have shape (4,), got {u.shape}")
            u = u.tolist()
        elif len(u) != N_INPUT:
            raise ValidationError(f"u must have 4 entries, got {len(u)}")
        fe = (0.0, 0.0, 0.0) if f_ext is None else _force(f_ext)
        if self._act is None and v_wind is None:
            self.floats = _rk4(self.floats, u, self.params, fe, h, n)
        else:
            if self._act is None:  # a wind velocity only: actuators ideal (no lag, no limits)
                self._act = Actuators(self.params, self.options)
            vw = _force(v_wind, "v_wind must be a finite (3,) air velocity in m/s")
            self.floats = fidelity_rk4(self.floats, u, self._act, h, n, fe, vw)
        if self._observer is not None:
            self._observer.push(self.floats)
        return self.floats


def _rk4(
    s: list[float],
    u,
    p: QuadParams,
    fe: tuple[float, float, float],
    h: float,
    substeps: int,
) -> list[float]:
    """``substeps`` classical RK4 steps of length ``h`` (s) on plain floats (state list (12,)).

    The same arithmetic as :func:`_deriv` and the RK4 update, operation for operation (results
    are bitwise equal), with the input-dependent terms hoisted out of the stages. The four
    stages of eqs. 4-5 are written out inline (no per-stage call, tuple or list): the plant
    step is dominated by interpreter overhead, so this is what makes it cheap.
    """
    x, y, z, phi, theta, psi, xd, yd, zd, phid, thetad, psid = s
    u1, u2, u3, u4 = u
    m, g, ix, iy, iz = p.m, p.g, p.ix, p.iy, p.iz
    a = u1 / m
    kdx, kdy, kdz = p.kd
    cx, cy, cz = kdx / m, kdy / m, kdz / m
    fx, fy, fz = fe[0] / m, fe[1] / m, fe[2] / m
    c_phi, c_theta, c_psi = iy - iz, iz - ix, ix - iy
    b_phi, b_theta, b_psi = u2 * p.l / ix, u3 * p.l / iy, u4 / iz
    cos, sin = math.cos, math.sin
    hh, h6 = 0.5 * h, h / 6.0
    for _ in range(substeps):
        # stage k1 at s: eqs. 4-5 (velocities are the derivative of positions / angles)
        cphi, sphi, cth, sth, cpsi, spsi = cos(phi), sin(phi), cos(theta), sin(theta), cos(psi), sin(psi)
        ax1 = a * (cpsi * sth * cphi + spsi * sphi) - cx * xd + fx
        ay1 = a * (spsi * sth * cphi - cpsi * sphi) - cy * yd + fy
        az1 = a * (cth * cphi) - g - cz * zd + fz
        ap1 = c_phi * thetad * psid / ix + b_phi
        at1 = c_theta * phid * psid / iy + b_theta
        as1 = c_psi * phid * thetad / iz + b_psi
        # stage k2 at s + h/2 k1
        vx2, vy2, vz2 = xd + hh * ax1, yd + hh * ay1, zd + hh * az1
        wp2, wt2, ws2 = phid + hh * ap1, thetad + hh * at1, psid + hh * as1
        ph, th, ps = phi + hh * phid, theta + hh * thetad, psi + hh * psid
        cphi, sphi, cth, sth, cpsi, spsi = cos(ph), sin(ph), cos(th), sin(th), cos(ps), sin(ps)
        ax2 = a * (cpsi * sth * cphi + spsi * sphi) - cx * vx2 + fx
        ay2 = a * (spsi * sth * cphi - cpsi * sphi) - cy * vy2 + fy
        az2 = a * (cth * cphi) - g - cz * vz2 + fz
        ap2 = c_phi * wt2 * ws2 / ix + b_phi
        at2 = c_theta * wp2 * ws2 / iy + b_theta
        as2 = c_psi * wp2 * wt2 / iz + b_psi
        # stage k3 at s + h/2 k2
        vx3, vy3, vz3 = xd + hh * ax2, yd + hh * ay2, zd + hh * az2
        wp3, wt3, ws3 = phid + hh * ap2, thetad + hh * at2, psid + hh * as2
        ph, th, ps = phi + hh * wp2, theta + hh * wt2, psi + hh * ws2
        cphi, sphi, cth, sth, cpsi, spsi = cos(ph), sin(ph), cos(th), sin(th), cos(ps), sin(ps)
        ax3 = a * (cpsi * sth * cphi + spsi * sphi) - cx * vx3 + fx
        ay3 = a * (spsi * sth * cphi - cpsi * sphi) - cy * vy3 + fy
        az3 = a * (cth * cphi) - g - cz * vz3 + fz
        ap3 = c_phi * wt3 * ws3 / ix + b_phi
        at3 = c_theta * wp3 * ws3 / iy + b_theta
        as3 = c_psi * wp3 * wt3 / iz + b_psi
        # stage k4 at s + h k3
        vx4, vy4, vz4 = xd + h * ax3, yd + h * ay3, zd + h * az3
        wp4, wt4, ws4 = phid + h * ap3, thetad + h * at3, psid + h * as3
        ph, th, ps = phi + h * wp3, theta + h * wt3, psi + h * ws3
        cphi, sphi, cth, sth, cpsi, spsi = cos(ph), sin(ph), cos(th), sin(th), cos(ps), sin(ps)
        ax4 = a * (cpsi * sth * cphi + spsi * sphi) - cx * vx4 + fx
        ay4 = a * (spsi * sth * cphi - cpsi * sphi) - cy * vy4 + fy
        az4 = a * (cth * cphi) - g - cz * vz4 + fz
        ap4 = c_phi * wt4 * ws4 / ix + b_phi
        at4 = c_theta * wp4 * ws4 / iy + b_theta
        as4 = c_psi * wp4 * wt4 / iz + b_psi
        # RK4 update: s += h/6 (k1 + 2 k2 + 2 k3 + k4)
        x = x + h6 * (xd + 2.0 * vx2 + 2.0 * vx3 + vx4)
        y = y + h6 * (yd + 2.0 * vy2 + 2.0 * vy3 + vy4)
        z = z + h6 * (zd + 2.0 * vz2 + 2.0 * vz3 + vz4)
        phi = phi + h6 * (phid + 2.0 * wp2 + 2.0 * wp3 + wp4)
        theta = theta + h6 * (thetad + 2.0 * wt2 + 2.0 * wt3 + wt4)
        psi = psi + h6 * (psid + 2.0 * ws2 + 2.0 * ws3 + ws4)
        xd = xd + h6 * (ax1 + 2.0 * ax2 + 2.0 * ax3 + ax4)
        yd = yd + h6 * (ay1 + 2.0 * ay2 + 2.0 * ay3 + ay4)
        zd = zd + h6 * (az1 + 2.0 * az2 + 2.0 * az3 + az4)
        phid = phid + h6 * (ap1 + 2.0 * ap2 + 2.0 * ap3 + ap4)
        thetad = thetad + h6 * (at1 + 2.0 * at2 + 2.0 * at3 + at4)
        psid = psid + h6 * (as1 + 2.0 * as2 + 2.0 * as3 + as4)
    return [x, y, z, phi, theta, psi, xd, yd, zd, phid, thetad, psid]


def mixing_matrix(km: float = QuadParams().km) -> np.ndarray:
    """(4, 4) matrix M of eq. 3, U = M F, rotors front F1, right F2, rear F3, left F4."""
    return np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [0.0, -1.0, 0.0, 1.0],
            [-1.0, 0.0, 1.0, 0.0],
            [-km, km, -km, km],
        ]
    )


def mix(f: np.ndarray, km: float = QuadParams().km) -> np.ndarray:
    """Rotor forces F (4,) [F1..F4] in N -> inputs U (4,) (eq. 3)."""
    f = np.asarray(f, dtype=float)
    if f.shape != (4,):
        raise ValidationError(f"F must have shape (4,), got {f.shape}")
    return mixing_matrix(km) @ f


def unmix(u: np.ndarray, km: float = QuadParams().km) -> np.ndarray:
    """Inputs U (4,) -> rotor forces F (4,) in N, the inverse of eq. 3."""
    u = np.asarray(u, dtype=float)
    if u.shape != (4,):
        raise ValidationError(f"U must have shape (4,), got {u.shape}")
    return np.linalg.solve(mixing_matrix(km), u)
