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
    uu = tuple(u.tolist())
    fe = _force(f_ext)
    s = x.tolist()
    rng = range(N_STATE)
    for _ in range(int(substeps)):
        k1 = _deriv(s, uu, p, fe)
        k2 = _deriv([s[i] + 0.5 * h * k1[i] for i in rng], uu, p, fe)
        k3 = _deriv([s[i] + 0.5 * h * k2[i] for i in rng], uu, p, fe)
        k4 = _deriv([s[i] + h * k3[i] for i in rng], uu, p, fe)
        s = [s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in rng]
    return np.array(s)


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
