# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Types of the dual-mode MPC: its options, one step's solution, and the formulation seam.

- :class:`MpcOptions`: solver and formulation options (frozen).
- :class:`MpcSolution`: the result of one step (applied input, plan, status), read-only.
- :class:`MpcSetup`: what every formulation of the QP is built from: one weight set at one hover
  heading, with its linear model (eq. 7), stabilising gain Kcl and terminal weight P (docs/maths.md
  §5, §6).
- :class:`Tracking`: one non-paper step's reference states and inputs, initial error and affine
  term (docs/maths.md §11), independent of the formulation.
- :class:`Formulation`: the plug-in seam; a formulation poses eq. 8 subject to eq. 12 for one
  :class:`MpcSetup` and solves it step by step (``dense.DenseFormulation``: the condensed QP;
  ``sparse_formulation.SparseFormulation``: the stage-wise QP, docs/maths.md §13).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from ..errors import ValidationError
from ..model.linearize import METHODS
from ..model.params import QuadParams
from .estimator import EstimatorOptions
from .lqr import DARE_EPSILON
from .qp import BACKENDS, QpSettings


#: Formulations of the QP (:func:`~.mpc.make_formulation`): "dense" (the condensed QP, the
#: paper's; default), "sparse" (stage-wise, cost linear in N, docs/maths.md §13) and "auto"
#: (sparse from :data:`AUTO_SPARSE_HORIZON` steps on).
FORMULATIONS = ("dense", "sparse", "auto")
#: Horizon N from which "auto" picks the sparse formulation: bench/RESULTS.md ("horizon"
#: table) has the dense step faster up to N ~ 60 and the sparse one faster from N ~ 60-100.
AUTO_SPARSE_HORIZON = 60


def resolved_formulation(formulation: str, horizon: int) -> str:
    """"dense" or "sparse": the formulation ``formulation`` (one of FORMULATIONS) selects for
    horizon N (steps)."""
    if formulation == "auto":
        return "sparse" if horizon >= AUTO_SPARSE_HORIZON else "dense"
    return formulation


@dataclass(frozen=True)
class MpcOptions:
    """Solver and formulation options.

    discretization: "euler" (paper eq. 7) or "zoh".
    solver: QP back-end, "daqp" (default: see bench/RESULTS.md) or "osqp" (``core.qp``).
    qp: back-end settings.
    soft_penalty_linear / soft_penalty_quadratic: exact-penalty weights on state-bound slacks.
    dare_epsilon: regularisation of R_i in the DARE only (docs/maths.md §5).
    fast_path: use the closed-form optimum when no bound is active (exact, see module doc).
    offset_free: estimate a world-frame disturbance force with a Kalman filter
        (:mod:`~quad_mpc_ros.core.control.estimator`), regulate to the steady-state target that cancels
        it and predict with it held over the horizon (docs/maths.md §11). False (default) is the paper's
        method, bit-identical to before.
    estimator: noise model and bounds of that filter (used only when offset_free).
    formulation: the QP's formulation, one of :data:`FORMULATIONS` ("dense" default: the
        paper's condensed QP; "sparse": stage-wise, docs/maths.md §13; "auto": by horizon).
        The sparse one needs soft_penalty_quadratic > 0. Both give the same answers.
    """

    discretization: str = "euler"
    solver: str = "daqp"
    qp: QpSettings = QpSettings()
    soft_penalty_linear: float = 1e5
    soft_penalty_quadratic: float = 1e2
    dare_epsilon: float = DARE_EPSILON
    fast_path: bool = True
    offset_free: bool = False
    estimator: EstimatorOptions = EstimatorOptions()
    formulation: str = "dense"

    def __post_init__(self) -> None:
        if self.formulation not in FORMULATIONS:
            raise ValidationError(
                f"formulation must be one of {FORMULATIONS}, got {self.formulation!r}")
        if self.formulation != "dense" and not self.soft_penalty_quadratic > 0:
            raise ValidationError("the sparse formulation needs soft_penalty_quadratic > 0")
        if self.solver not in BACKENDS:
            raise ValidationError(f"solver must be one of {BACKENDS}, got {self.solver!r}")
        if self.discretization not in METHODS:
            raise ValidationError(
                f"discretization must be one of {METHODS}, got {self.discretization!r}")
        if not (self.soft_penalty_linear > 0 and self.soft_penalty_quadratic >= 0):
            raise ValidationError("soft penalties must be positive (linear) and >= 0 (quadratic)")


class MpcSolution:
    """Result of one MPC step.

    u: (4,) applied input [U1 (N), U2 (N), U3 (N), U4 (N m)], always finite, U1 within limits.
    g: (N, 4) optimal perturbations g_k (zeros on fallback).
    predicted_states: (N, 12) predicted absolute states X_1..X_N (linear model).
    predicted_inputs: (N, 4) predicted absolute inputs U_0..U_{N-1} (U_0 before clipping).
    status: "closed_form", the QP back-end's status text, or "fallback: <reason>".
    method: "closed_form" | "qp" | "fallback" (the back-end is MpcOptions.solver).
    iterations: QP solver iterations (0 for the closed form).
    solve_time: wall time of the step (s).
    stage_cost: dX0' Q dX0 + dU0' R dU0 for the applied input.
    cost: the plan's cost J (eq. 8) including the terminal term.
    disturbance: (3,) world-frame force (N) the plan was made with (zeros in paper mode).

    Read-only. g, predicted_states, predicted_inputs, stage_cost and cost may be given, or left
    to ``plan``: a callable returning them as a dict, run on the first access of any of them
    (the control loop reads only ``u``; the plan costs a few matrix products per step).
    The values are the same either way: ``plan`` evaluates the expressions the step would have.
    """

    __slots__ = ("_u", "_status", "_method", "_iterations", "_solve_time", "_disturbance",
                 "_plan", "_lazy")
    _LAZY = ("g", "predicted_states", "predicted_inputs", "stage_cost", "cost")

    def __init__(self, u: np.ndarray, status: str, method: str, iterations: int,
                 solve_time: float, disturbance: np.ndarray | None = None, *,
                 g: np.ndarray | None = None, predicted_states: np.ndarray | None = None,
                 predicted_inputs: np.ndarray | None = None, stage_cost: float | None = None,
                 cost: float | None = None, plan: Callable[[], dict] | None = None) -> None:
        self._u, self._status, self._method = u, status, method
        self._iterations, self._solve_time = iterations, solve_time
        self._disturbance = disturbance
        self._plan = plan
        self._lazy = None if plan is not None else {
            "g": g, "predicted_states": predicted_states, "predicted_inputs": predicted_inputs,
            "stage_cost": stage_cost, "cost": cost}

    def _get(self, name: str):
        if self._lazy is None:
            assert self._plan is not None  # set whenever _lazy is not (typing only)
            self._lazy = self._plan()
            self._plan = None
        return self._lazy[name]

    u = property(lambda self: self._u, doc="(4,) applied input")
    status = property(lambda self: self._status, doc="solver status text")
    method = property(lambda self: self._method, doc='"closed_form" | "qp" | "fallback"')
    iterations = property(lambda self: self._iterations, doc="QP iterations")
    solve_time = property(lambda self: self._solve_time, doc="wall time of the step (s)")
    g = property(lambda self: self._get("g"), doc="(N, 4) perturbations")
    predicted_states = property(lambda self: self._get("predicted_states"),
                                doc="(N, 12) predicted states X_1..X_N")
    predicted_inputs = property(lambda self: self._get("predicted_inputs"),
                                doc="(N, 4) predicted inputs U_0..U_{N-1}")
    stage_cost = property(lambda self: self._get("stage_cost"), doc="stage cost of U_0")
    cost = property(lambda self: self._get("cost"), doc="plan cost J (eq. 8)")

    @property
    def disturbance(self) -> np.ndarray:
        """(3,) world-frame force (N) the plan was made with (zeros in paper mode)."""
        if self._disturbance is None:
            self._disturbance = np.zeros(3)
        return self._disturbance

    @property
    def fallback(self) -> bool:
        """True when the stabilising law was applied because the QP had no usable solution."""
        return self._method == "fallback"

    def __repr__(self) -> str:
        return (f"MpcSolution(u={self._u!r}, status={self._status!r}, method={self._method!r}, "
                f"iterations={self._iterations}, solve_time={self._solve_time!r})")


@dataclass(frozen=True, eq=False)
class MpcSetup:
    """One weight set at one hover heading: the data every formulation is built from.

    params: vehicle model (limits: ``params.limits``); horizon: N (steps); dt: T (s); yaw: hover
    heading of the linearisation (rad); q (12,), r (4,): Q_i, R_i diagonals (validated);
    ue (4,): hover input [m g, 0, 0, 0] (N, N m); a (12, 12), b (12, 4): hover model (eq. 7,
    ``options.discretization``); k (4, 12): stabilising gain Kcl; p (12, 12): terminal weight P
    (DARE solution). Arrays are shared, never changed.
    """

    params: QuadParams
    horizon: int
    dt: float
    yaw: float
    q: np.ndarray
    r: np.ndarray
    ue: np.ndarray
    a: np.ndarray
    b: np.ndarray
    k: np.ndarray
    p: np.ndarray


@dataclass(frozen=True, eq=False)
class Tracking:
    """One step toward a steady-state target or along a reference (docs/maths.md §11).

    e0 (12,): initial error X - X_ref,0 (yaw wrapped to [-pi, pi)); c (12N,): affine term C_k =
    A X_ref,k + B dU_ref,k + E d - X_ref,k+1 of the error dynamics, or None for a fixed target
    (C = 0); states: X_ref,0..N (N+1, 12) (absolute), or for a fixed target its steady state
    X_s (12,), held over the horizon; inputs: dU_ref,0..N-1 (N, 4) (to Ue), or dU_s (4,);
    horizon: N. :attr:`r_states` (N+1, 12) and :attr:`r_inputs` (N, 4) give both kinds as arrays over the
    horizon (a fixed target's built at first read: a closed-form step toward it needs only
    its first row).
    """

    e0: np.ndarray
    c: np.ndarray | None
    states: np.ndarray
    inputs: np.ndarray
    horizon: int

    @cached_property
    def r_states(self) -> np.ndarray:
        """(N+1, 12) X_ref,0..N (a fixed target's steady state repeated)."""
        s = self.states
        return s if s.ndim == 2 else s[None, :].repeat(self.horizon + 1, axis=0)

    @cached_property
    def r_inputs(self) -> np.ndarray:
        """(N, 4) dU_ref,0..N-1 (a fixed target's dU_s repeated)."""
        u = self.inputs
        return u if u.ndim == 2 else u[None, :].repeat(self.horizon, axis=0)

    @property
    def input0(self) -> np.ndarray:
        """(4,) dU_ref,0, the reference input offset of the command sent now."""
        return self.inputs[0] if self.inputs.ndim == 2 else self.inputs

    @property
    def steady(self) -> tuple[float, float, float] | None:
        """A fixed target's (dU1_s N, phi_s rad, theta_s rad), the offsets of the U1, phi and
        theta rows at every step of the horizon; None for a reference."""
        if self.states.ndim == 2:
            return None
        return float(self.inputs[0]), float(self.states[3]), float(self.states[4])


class Formulation(Protocol):
    """A formulation of eq. 8 subject to eq. 12 for one :class:`MpcSetup`, solved step by step.

    Built as ``Formulation(setup, options)`` (raising WeightsError when the weights cannot make
    its QP); holds the per-step solver state (warm start, QP back-ends). Each step returns an
    :class:`MpcSolution` whose ``u`` is finite with U1 within the limits: when the QP has no
    usable answer, the stabilising law (U1 clipped) with method "fallback".
    """

    setup: MpcSetup

    def prepare(self) -> None:
        """Set the QP back-ends up now (not at the first constrained step); answers unchanged."""

    def reset(self) -> None:
        """Forget the warm start and the back-ends' state: the next step is a fresh one's."""

    def solve_regulation(self, dx0: np.ndarray, target: np.ndarray, t0: float) -> MpcSolution:
        """The paper's step: dx0 (12,) error to the fixed target (4,) [position (m), yaw (rad)],
        no disturbance; t0: ``time.perf_counter()`` at the start of the step."""

    def solve_tracking(self, tracking: Tracking, d: np.ndarray, t0: float) -> MpcSolution:
        """A step along ``tracking`` with disturbance d (3,) (N, world frame) held over the
        horizon (the solution reports d)."""
