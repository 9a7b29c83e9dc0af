# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Offset-free tracking and references for the MPC (docs/maths.md §11), formulation-independent.

Two pieces, both chosen or built once by :class:`~.mpc.MPC`:

- the disturbance strategy (:class:`OffsetStrategy`), fixed by ``MpcOptions.offset_free`` at
  construction: :class:`PaperStrategy` (the paper's method: no estimate, only a disturbance the
  caller passes) or :class:`OffsetFreeStrategy` (a Kalman filter estimates a world-frame force
  d̂ every step, :mod:`.estimator`);
- :class:`ReferenceTracker`: for a step toward a steady-state target with d, or along a
  :class:`~.reference.Reference`, the reference states and inputs, the initial error and the
  affine term of the error dynamics (:class:`~.mpc_types.Tracking`), which any formulation then
  solves.

Errors e = X - X_ref, v = dU - dU_ref obey e_{k+1} = Phi e_k + B g_k + C_k under the law
v_k = -Kcl e_k + g_k, with C_k = A X_ref,k + B dU_ref,k + E d - X_ref,k+1 (zero for the
steady-state target, which is an equilibrium of the model with d held).
"""
from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from ..errors import ValidationError
from ..model.params import QuadParams
from .estimator import DisturbanceEstimator
from .mpc_types import MpcOptions, MpcSetup, Tracking
from .reference import Reference
from .steady_state import FeedForward, reference_states, steady_state_arrays


def checked_disturbance(given: np.ndarray) -> np.ndarray:
    """``given`` as a finite (3,) float array (N, world frame); raises ValidationError."""
    given = np.asarray(given, dtype=float)
    if given.shape != (3,) or not np.isfinite(given).all():
        raise ValidationError(f"disturbance must be a finite (3,) force, got {given!r}")
    return given


class OffsetStrategy(Protocol):
    """Where a step's disturbance d (3,) (N, world frame) comes from."""

    #: The disturbance filter, or None (paper mode).
    estimator: DisturbanceEstimator | None

    def disturbance(self, x: np.ndarray, given: np.ndarray | None, applied: np.ndarray | None,
                    yaw: float, interval: float | None = None) -> np.ndarray | None:
        """d to plan with at state x (12,) and hover heading yaw (rad): ``given`` (checked) if
        not None, else the strategy's estimate, or None for no disturbance. applied: (4,) input
        applied over the interval that ended at x (None: the last recorded one); interval: its
        length (s; None: one period T; docs/maths.md §11.4)."""

    def record(self, u: np.ndarray) -> None:
        """Note the input (4,) this step applies (for the next step's estimate)."""

    def last_input(self) -> np.ndarray | None:
        """The input (4,) recorded last, or None."""

    def reset(self) -> None:
        """Forget the estimate and the recorded input (a new episode)."""


class PaperStrategy:
    """The paper's method: no estimate; d is only what the caller passes (no-op otherwise)."""

    estimator: DisturbanceEstimator | None = None

    def __init__(self) -> None:
        self._last_u: np.ndarray | None = None

    def disturbance(self, x: np.ndarray, given: np.ndarray | None, applied: np.ndarray | None,
                    yaw: float, interval: float | None = None) -> np.ndarray | None:
        """``given`` checked (ValidationError), or None."""
        return None if given is None else checked_disturbance(given)

    def record(self, u: np.ndarray) -> None:
        """Keep u (for :meth:`last_input`: latency compensation)."""
        self._last_u = u

    def last_input(self) -> np.ndarray | None:
        """The input (4,) recorded last, or None."""
        return self._last_u

    def reset(self) -> None:
        """Forget the last input."""
        self._last_u = None


class OffsetFreeStrategy:
    """Offset-free mode: a Kalman filter updated with every measured state estimates d̂.

    params, dt (s): the controller's model; options: its ``discretization`` and ``estimator``
    (the filter's noise model); yaw: initial heading (rad).
    """

    def __init__(self, params: QuadParams, dt: float, options: MpcOptions, yaw: float) -> None:
        self.estimator: DisturbanceEstimator | None = DisturbanceEstimator(
            params, dt, options.discretization, yaw, options.estimator)
        self._last_u: np.ndarray | None = None

    def disturbance(self, x: np.ndarray, given: np.ndarray | None, applied: np.ndarray | None,
                    yaw: float, interval: float | None = None) -> np.ndarray | None:
        """Update the filter with x (at heading yaw) and the input applied over the last
        ``interval`` s; ``given`` (checked) overrides the estimate."""
        est = self.estimator
        assert est is not None  # always set here (typing only)
        est.set_yaw(yaw)
        d = est.update(x, self._last_u if applied is None else applied, interval)  # a new array
        return d if given is None else checked_disturbance(given)

    def record(self, u: np.ndarray) -> None:
        """Keep u as the default ``applied`` of the next step."""
        self._last_u = u

    def last_input(self) -> np.ndarray | None:
        """The input (4,) recorded last, or None."""
        return self._last_u

    def reset(self) -> None:
        """Reset the filter (d̂ = 0 from the next measurement) and forget the last input."""
        assert self.estimator is not None  # always set here (typing only)
        self.estimator.reset()
        self._last_u = None


def offset_strategy(params: QuadParams, dt: float, options: MpcOptions,
                    yaw: float = 0.0) -> OffsetStrategy:
    """The strategy ``options.offset_free`` selects (module doc)."""
    if options.offset_free:
        return OffsetFreeStrategy(params, dt, options, yaw)
    return PaperStrategy()


class ReferenceTracker:
    """The :class:`~.mpc_types.Tracking` of a step (module doc) for one vehicle model.

    params: the controller's model; e: (12, 3) disturbance input matrix E
    (:func:`~.estimator.disturbance_matrix`). The feed-forward of the current heading is kept.
    """

    def __init__(self, params: QuadParams, e: np.ndarray) -> None:
        self._params, self._e = params, e
        self._ff: FeedForward | None = None

    def feedforward(self, yaw: float) -> FeedForward:
        """The :class:`FeedForward` at hover heading ``yaw`` (rad), rebuilt when it changes."""
        if self._ff is None or self._ff.yaw != yaw:
            self._ff = FeedForward(self._params, yaw)
        return self._ff

    def tracking(self, x: np.ndarray, target: np.ndarray, ref: Reference | None, d: np.ndarray,
                 setup: MpcSetup) -> Tracking:
        """Reference states and inputs, initial error and affine term of one step.

        x: (12,) state; target: (4,) fixed target [m, m, m, rad] (used when ref is None);
        ref: a reference with N + 1 entries or None; d: (3,) disturbance (N); setup: the
        current weight set (horizon, hover model at its heading).
        Fixed target: X_ref,k = X_s, dU_ref,k = dU_s (steady-state target), so C = 0.
        Reference: X_ref,k, dU_ref,k from the feed-forward; C_k = A X_ref,k + B dU_ref,k + E d
        - X_ref,k+1, the part of the reference the model cannot follow by itself.
        """
        n, ff = setup.horizon, self.feedforward(setup.yaw)
        if ref is None:
            phi, theta, du1 = ff.steady(d)
            states, inputs = steady_state_arrays(target, phi, theta, du1)  # held over the horizon
            c, first = None, states
        else:
            states, inputs = reference_states(ref, d, ff)
            c = (states[:-1] @ setup.a.T + inputs @ setup.b.T + self._e @ d - states[1:]).ravel()
            first = states[0]
        e0 = x - first  # first: X_ref,0
        e0[5] = (x[5] - first[5] + math.pi) % (2.0 * math.pi) - math.pi
        return Tracking(e0, c, states, inputs, n)
