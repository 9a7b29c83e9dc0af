"""Vehicle parameters and limits: the Quanser QBall 2 table (paper Table 1, SPEC section 2).

This module is the one place the table lives; everything else takes a :class:`QuadParams`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Mapping


@dataclass(frozen=True)
class Limits:
    """Operating limits (paper Table 1, eq. 12).

    angle_max: bound on |phi|, |theta| and on the yaw error |psi - psi_target| (rad).
    rate_max:  bound on |phi_dot|, |theta_dot|, |psi_dot| (rad/s).
    u1_min, u1_max: bounds on the total thrust U1 (N).
    """

    angle_max: float = 0.35
    rate_max: float = 2.10
    u1_min: float = 0.0
    u1_max: float = 40.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v):
                raise ValueError(f"Limits.{f.name} must be finite, got {v!r}")
        if self.angle_max <= 0 or self.rate_max <= 0:
            raise ValueError("Limits.angle_max and Limits.rate_max must be positive")
        if not self.u1_min < self.u1_max:
            raise ValueError(f"Limits.u1_min ({self.u1_min}) must be < u1_max ({self.u1_max})")


@dataclass(frozen=True)
class QuadParams:
    """Quadcopter model parameters, SI units. Defaults: QBall 2 (paper Table 1).

    g: gravity (m/s^2); m: mass (kg); l: arm length (m); ix, iy, iz: inertias (kg m^2);
    kd: translational drag coefficients (x, y, z) (kg/s); km: rotor torque/force constant (m),
    not in the paper (SPEC 1, choice); dt: sampling time T (s); horizon: MPC horizon N (steps).
    """

    g: float = 9.81
    m: float = 1.79
    l: float = 0.3
    ix: float = 0.03
    iy: float = 0.03
    iz: float = 0.04
    kd: tuple[float, float, float] = (0.1, 0.1, 0.1)
    km: float = 0.01
    dt: float = 0.1
    horizon: int = 30
    limits: Limits = field(default_factory=Limits)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kd", tuple(float(k) for k in self.kd))
        if len(self.kd) != 3:
            raise ValueError(f"QuadParams.kd must have 3 entries, got {len(self.kd)}")
        for name in ("g", "m", "l", "ix", "iy", "iz", "km", "dt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"QuadParams.{name} must be finite and > 0, got {v!r}")
        if any(not (math.isfinite(k) and k >= 0) for k in self.kd):
            raise ValueError(f"QuadParams.kd must be finite and >= 0, got {self.kd!r}")
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"QuadParams.horizon must be a positive integer, got {self.horizon!r}")

    @property
    def hover_thrust(self) -> float:
        """Thrust that balances gravity, m*g (N)."""
        return self.m * self.g

    def with_overrides(self, overrides: Mapping[str, Any]) -> "QuadParams":
        """Return a copy with the named fields replaced (``limits`` may be a mapping)."""
        kw = dict(overrides)
        if isinstance(kw.get("limits"), Mapping):
            kw["limits"] = replace(self.limits, **kw["limits"])
        unknown = set(kw) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"unknown QuadParams field(s): {sorted(unknown)}")
        return replace(self, **kw)
