"""Nonlinear quadcopter model (paper eqs. 3-5, SPEC sections 1 and 3).

State ``x`` (12,), SI units: [x, y, z, phi, theta, psi, xd, yd, zd, phid, thetad, psid]
(ENU position, ZYX Euler angles, their rates). Input ``u`` (4,): [U1 (N), U2 (N), U3 (N), U4 (N m)].

The integrator works on Python floats rather than small numpy arrays: for a 12-state model the
per-call overhead of numpy dominates, and the plant step must not be the episode's bottleneck.
"""
from __future__ import annotations

import math

import numpy as np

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
        raise ValueError(f"x must have shape (12,), got {x.shape}")
    if u.shape != (N_INPUT,):
        raise ValueError(f"u must have shape (4,), got {u.shape}")
    return x, u


def _force(f_ext: np.ndarray | None) -> tuple[float, float, float]:
    if f_ext is None:
        return (0.0, 0.0, 0.0)
    f = np.asarray(f_ext, dtype=float)
    if f.shape != (3,) or not np.all(np.isfinite(f)):
        raise ValueError(f"f_ext must be a finite (3,) force in N, got {f_ext!r}")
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

    Fixed-step classical RK4 with ``substeps`` equal sub-steps (SPEC 3).
    x: (12,) state; u: (4,) input; dt: step length (s), default ``p.dt``; f_ext: optional (3,)
    external world-frame force (N), held over the step. Returns the (12,) state.
    Non-finite values propagate (the caller decides what divergence means).
    """
    x, u = _check(x, u)
    if dt is None:
        dt = p.dt
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    h = dt / substeps
    fe = _force(f_ext)
    return np.array(_rk4(x.tolist(), tuple(u.tolist()), p, fe, h, int(substeps)))


def _rk4(
    s: list[float],
    u: tuple[float, float, float, float],
    p: QuadParams,
    fe: tuple[float, float, float],
    h: float,
    substeps: int,
) -> list[float]:
    """``substeps`` classical RK4 steps of length ``h`` (s) on plain floats (state list (12,)).

    The same arithmetic as :func:`_deriv` and the RK4 update, operation for operation (results
    are bitwise equal), with the input-dependent terms hoisted out of the stages and no
    per-stage list building: the plant step is dominated by interpreter overhead.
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

    def acc(ph, th, ps, vx, vy, vz, wp, wt, ws):  # eqs. 4-5: (xdd, ydd, zdd, phidd, ...)
        cphi, sphi = cos(ph), sin(ph)
        cth, sth = cos(th), sin(th)
        cpsi, spsi = cos(ps), sin(ps)
        return (
            a * (cpsi * sth * cphi + spsi * sphi) - cx * vx + fx,
            a * (spsi * sth * cphi - cpsi * sphi) - cy * vy + fy,
            a * (cth * cphi) - g - cz * vz + fz,
            c_phi * wt * ws / ix + b_phi,
            c_theta * wp * ws / iy + b_theta,
            c_psi * wp * wt / iz + b_psi,
        )

    for _ in range(substeps):
        # k1 (velocities are the derivative of positions / angles)
        a1 = acc(phi, theta, psi, xd, yd, zd, phid, thetad, psid)
        # k2 at s + h/2 k1
        v2 = (xd + hh * a1[0], yd + hh * a1[1], zd + hh * a1[2],
              phid + hh * a1[3], thetad + hh * a1[4], psid + hh * a1[5])
        a2 = acc(phi + hh * phid, theta + hh * thetad, psi + hh * psid, *v2)
        # k3 at s + h/2 k2
        v3 = (xd + hh * a2[0], yd + hh * a2[1], zd + hh * a2[2],
              phid + hh * a2[3], thetad + hh * a2[4], psid + hh * a2[5])
        a3 = acc(phi + hh * v2[3], theta + hh * v2[4], psi + hh * v2[5], *v3)
        # k4 at s + h k3
        v4 = (xd + h * a3[0], yd + h * a3[1], zd + h * a3[2],
              phid + h * a3[3], thetad + h * a3[4], psid + h * a3[5])
        a4 = acc(phi + h * v3[3], theta + h * v3[4], psi + h * v3[5], *v4)
        x = x + h6 * (xd + 2.0 * v2[0] + 2.0 * v3[0] + v4[0])
        y = y + h6 * (yd + 2.0 * v2[1] + 2.0 * v3[1] + v4[1])
        z = z + h6 * (zd + 2.0 * v2[2] + 2.0 * v3[2] + v4[2])
        phi = phi + h6 * (phid + 2.0 * v2[3] + 2.0 * v3[3] + v4[3])
        theta = theta + h6 * (thetad + 2.0 * v2[4] + 2.0 * v3[4] + v4[4])
        psi = psi + h6 * (psid + 2.0 * v2[5] + 2.0 * v3[5] + v4[5])
        xd = xd + h6 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
        yd = yd + h6 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
        zd = zd + h6 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])
        phid = phid + h6 * (a1[3] + 2.0 * a2[3] + 2.0 * a3[3] + a4[3])
        thetad = thetad + h6 * (a1[4] + 2.0 * a2[4] + 2.0 * a3[4] + a4[4])
        psid = psid + h6 * (a1[5] + 2.0 * a2[5] + 2.0 * a3[5] + a4[5])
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
        raise ValueError(f"F must have shape (4,), got {f.shape}")
    return mixing_matrix(km) @ f


def unmix(u: np.ndarray, km: float = QuadParams().km) -> np.ndarray:
    """Inputs U (4,) -> rotor forces F (4,) in N, the inverse of eq. 3."""
    u = np.asarray(u, dtype=float)
    if u.shape != (4,):
        raise ValueError(f"U must have shape (4,), got {u.shape}")
    return np.linalg.solve(mixing_matrix(km), u)
