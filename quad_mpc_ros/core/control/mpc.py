# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Dual-mode MPC: perturbations on a stabilising LQR law (paper eqs. 8-12, docs/maths.md §5).

:class:`MPC` is the front end: it checks a step's inputs, relinearises at the target's heading,
takes the step's disturbance from its offset strategy and hands the step to its formulation of
the QP. The pieces live in their own modules (all re-exported here, so
``from quad_mpc_ros.core.control.mpc import ...`` keeps working):

- :mod:`.condensed`: the condensed-QP algebra (:func:`prediction_matrices` eqs. 9, 11,
  :func:`condensed_cost` eq. 8, :func:`bounded_rows` eq. 12, :func:`closed_form_maps`,
  :func:`offset_maps`, :func:`step_maps`), pure functions of one weight set;
- :mod:`.mpc_types`: :class:`MpcOptions`, :class:`MpcSolution`, and the seam's types
  :class:`MpcSetup`, :class:`Tracking`, :class:`Formulation`;
- :mod:`.dense`: :class:`DenseFormulation`, the condensed QP with its closed-form fast path;
- :mod:`.offset_free`: the disturbance strategy (paper / offset-free, fixed by
  ``MpcOptions.offset_free``) and the reference tracker (docs/maths.md §11).

The formulation seam. For every weight set and hover heading, :meth:`MPC._build` computes the
linear model (eq. 7), the stabilising gain Kcl and the terminal weight P (DARE, docs/maths.md §6)
into an :class:`MpcSetup` and calls :func:`make_formulation` ``(setup, options)``, which returns
an object satisfying the :class:`Formulation` Protocol; the MPC keeps it until the weights or the
heading change (a new one then starts without warm start). Per step the MPC calls
``solve_regulation(dx0, target, t0)`` (the paper's step: error dx0 (12,) to a fixed target (4,),
no disturbance) or ``solve_tracking(tracking, d, t0)`` (a :class:`Tracking` with reference states
and inputs, initial error e0 and affine term C, and a disturbance d (3,)); each returns an
:class:`MpcSolution` with a finite input (the stabilising law as fallback). ``prepare()`` sets
the QP back-ends up ahead of a step, ``reset()`` forgets warm start and back-end state, and
``setup`` gives Kcl and P back (:attr:`MPC.gain`, :attr:`MPC.terminal_weight`). A formulation
owns its per-step state (warm start, back-ends); validation, relinearisation, disturbance
estimation and the choice of step stay here. ``MpcOptions.formulation`` picks the formulation:
"dense" (:class:`DenseFormulation`, default) or "sparse" (:class:`SparseFormulation`, the
stage-wise QP of docs/maths.md §13, whose cost grows linearly with N), or "auto" (by N).
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..errors import ValidationError
from ..model.linearize import hover_model
from ..model.params import QuadParams
from .condensed import (
    ANGLE_IDX, BOUNDED_IDX, HARD_TOL, RATE_IDX, BoundedRows, CondensedCost, OffsetMaps,
    Prediction, StepMaps, bounded_rows, closed_form_maps, condensed_cost, offset_maps,
    prediction_matrices, step_maps, unconstrained_map,
)
from .dense import DenseFormulation
from .estimator import DisturbanceEstimator, disturbance_matrix
from .lqr import stabilizing_gain
from .mpc_types import (
    FORMULATIONS, Formulation, MpcOptions, MpcSetup, MpcSolution, Tracking, resolved_formulation,
)
from .offset_free import ReferenceTracker, offset_strategy
from .reference import Reference
from .sent_commands import Latency
from .sparse_formulation import SparseFormulation
from .weights import PAPER_LEARNED, validate_weights

__all__ = [
    "ANGLE_IDX", "BOUNDED_IDX", "FORMULATIONS", "HARD_TOL", "MPC", "RATE_IDX", "BoundedRows",
    "CondensedCost", "DenseFormulation", "Formulation", "MpcOptions", "MpcSetup", "MpcSolution",
    "OffsetMaps", "Prediction", "SparseFormulation", "StepMaps", "Tracking", "bounded_rows",
    "closed_form_maps", "condensed_cost", "make_formulation", "offset_maps",
    "prediction_matrices", "step_maps", "unconstrained_map",
]

_ORIGIN = np.zeros(3)  # solve's default target (one shared array, as a default argument was)
#: Hover models (eq. 7) kept per MPC, one per heading: a weight change (tuning, the node's
#: q_weights) reuses the model of the current heading; headings beyond this many are rebuilt.
MODEL_CACHE_SIZE = 8


def make_formulation(setup: MpcSetup, options: MpcOptions) -> Formulation:
    """The QP formulation for ``setup`` that ``options.formulation`` selects (module doc):
    :class:`DenseFormulation` or :class:`SparseFormulation` (docs/maths.md §13; "auto": by
    the horizon, :func:`~.mpc_types.resolved_formulation`).

    Raises WeightsError when the weights cannot make its QP (a singular Hessian).
    """
    if resolved_formulation(options.formulation, setup.horizon) == "sparse":
        return SparseFormulation(setup, options)
    return DenseFormulation(setup, options)


class MPC:
    """Dual-mode MPC guidance for the quadcopter (paper Section 3).

    params: vehicle model; q: (12,) Q_i diagonal; r: (4,) R_i diagonal; horizon: N (steps);
    dt: T (s); options: :class:`MpcOptions`. Defaults: QBall 2, paper-learned weights, N=30, T=0.1.
    Raises ValidationError (a ValueError) for a bad horizon or dt, WeightsError for weights that
    cannot make this MPC.
    """

    def __init__(
        self,
        params: QuadParams = QuadParams(),
        q: np.ndarray = PAPER_LEARNED.q,
        r: np.ndarray = PAPER_LEARNED.r,
        horizon: int | None = None,
        dt: float | None = None,
        options: MpcOptions = MpcOptions(),
    ) -> None:
        self.params = params
        self.horizon = int(params.horizon if horizon is None else horizon)
        if self.horizon < 1 or self.horizon != (params.horizon if horizon is None else horizon):
            raise ValidationError(f"horizon must be a positive integer, got {horizon!r}")
        self.dt = float(params.dt if dt is None else dt)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValidationError(f"dt must be finite and > 0, got {dt!r}")
        self.options = options
        self.ue = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
        self.q, self.r = validate_weights(q, r)
        self._yaw = 0.0
        self._models: dict[float, tuple[np.ndarray, np.ndarray]] = {}  # yaw -> (A, B), eq. 7
        self._formulation = self._build(self.q, self.r, self._yaw)
        self._tracker = ReferenceTracker(
            params, disturbance_matrix(params, self.dt, options.discretization))
        self._offset = offset_strategy(params, self.dt, options, self._yaw)
        self._predictor: DisturbanceEstimator | None = None  # latency compensation's model
        self._ue = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
        self._target_key: list | None = None  # values of the last checked target ...
        self._target = np.zeros(4)  # ... and its (4,) array (read-only, solutions keep it)

    # ------------------------------------------------------------------ set-up
    def set_weights(self, q: np.ndarray, r: np.ndarray) -> None:
        """Replace Q_i, R_i diagonals; rebuilds gain, terminal weight and QP (once per set):
        what depends on the weights. The hover model of the heading (eq. 7) is reused."""
        q, r = validate_weights(q, r)
        self._formulation = self._build(q, r, self._yaw)
        self.q, self.r = q, r

    def check_weights(self, q: np.ndarray, r: np.ndarray, yaw: float | None = None) -> None:
        """Raise ValueError (WeightsError, ValidationError) with the reason when (q, r) cannot
        make this MPC: invalid values, no stabilising LQR law, or a singular QP Hessian.
        Changes nothing (costs one build).

        yaw: hover heading to check at (rad), default the current one.
        """
        q, r = validate_weights(q, r)
        self._build(q, r, self._yaw if yaw is None else float(yaw))

    def prepare(self) -> None:
        """Set the hard-bound QP back-end up now instead of at the first constrained step.

        For real-time loops: the set-up (factorisation, allocation; a few ms) then happens when
        the weights change, not inside a control step. Answers are unchanged.
        """
        self._formulation.prepare()

    def _predicted(self, x: np.ndarray, applied: np.ndarray | None, latency: Latency) -> np.ndarray:
        """x (12,) predicted over ``latency``: s ahead with the input applied (default: the
        last answer, else hover) held, or over (duration s, u (4,)) segments in turn (the
        commands already sent, core.control.sent_commands); on the estimator's model (with
        d̂), or in paper mode a model of its own (no d)."""
        if self._predictor is None:
            self._predictor = self._offset.estimator or DisturbanceEstimator(
                self.params, self.dt, self.options.discretization, self._yaw)
        self._predictor.set_yaw(self._yaw)
        if isinstance(latency, (int, float)):
            u = applied if applied is not None else self._offset.last_input()
            latency = [(float(latency), self._ue if u is None else u)]
        for duration, u_held in latency:
            x = self._predictor.predict(x, u_held, duration)
        return x

    def reset(self) -> None:
        """Forget the previous plan and the QP back-ends' state (warm start, active set).

        The next solve behaves exactly as the first solve of a new MPC with the same weights,
        without rebuilding the condensed matrices (use at the start of a new episode).
        """
        self._formulation.reset()
        self._offset.reset()

    @property
    def estimator(self) -> DisturbanceEstimator | None:
        """The disturbance filter (offset-free mode), or None (paper mode)."""
        return self._offset.estimator

    @property
    def disturbance(self) -> np.ndarray:
        """(3,) current disturbance estimate d̂ (N, world frame); zeros in paper mode."""
        est = self._offset.estimator
        return np.zeros(3) if est is None else est.disturbance

    @property
    def formulation(self) -> Formulation:
        """The QP formulation of the current weight set and heading (module doc)."""
        return self._formulation

    @property
    def gain(self) -> np.ndarray:
        """(4, 12) stabilising gain Kcl of the current weight set."""
        return self._formulation.setup.k

    @property
    def terminal_weight(self) -> np.ndarray:
        """(12, 12) terminal weight P (DARE solution) of the current weight set."""
        return self._formulation.setup.p

    def _build(self, q: np.ndarray, r: np.ndarray, yaw: float) -> Formulation:
        """The formulation for weights (q, r) linearised at heading ``yaw`` (rad): model (eq. 7),
        gain and terminal weight (docs/maths.md §6), then :func:`make_formulation`."""
        a, b = self._hover_model(yaw)
        k, p = stabilizing_gain(a, b, q, r, self.options.dare_epsilon)
        setup = MpcSetup(params=self.params, horizon=self.horizon, dt=self.dt, yaw=float(yaw),
                         q=q, r=r, ue=self.ue, a=a, b=b, k=k, p=p)
        return make_formulation(setup, self.options)

    def _hover_model(self, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """(A (12, 12), B (12, 4)) of eq. 7 at heading ``yaw`` (rad), cached: it depends on the
        vehicle, T, the discretisation and the heading only, not on the weights. The arrays are
        read-only (formulations share them, MpcSetup)."""
        key = float(yaw)
        model = self._models.get(key)
        if model is None:
            a, b = hover_model(self.params, self.dt, self.options.discretization, key)
            a.setflags(write=False)
            b.setflags(write=False)
            if len(self._models) >= MODEL_CACHE_SIZE:
                del self._models[next(iter(self._models))]  # the oldest heading
            model = self._models[key] = (a, b)
        return model

    # ------------------------------------------------------------------ per step
    def error_state(self, x: np.ndarray, target: np.ndarray) -> np.ndarray:
        """dX (12,) = X - X_target with the yaw error wrapped to [-pi, pi)."""
        s = x.tolist()  # on floats: the same IEEE operations, without numpy's per-call cost
        t = target.tolist() if isinstance(target, np.ndarray) else list(target)
        s[5] = (s[5] - t[3] + math.pi) % (2.0 * math.pi) - math.pi
        s[0] -= t[0]
        s[1] -= t[1]
        s[2] -= t[2]
        return np.array(s)

    def _check_inputs(self, x: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x (12,), target (4,)) from the caller's values; raises ValidationError on bad shapes
        or non-finite values. The target array is the step's own (never changed afterwards):
        the last checked one is reused while the caller passes the same values (the usual case)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (12,):
            raise ValidationError(f"x must have shape (12,), got {x.shape}")
        if not math.isfinite(sum(x.tolist())) and not np.isfinite(x).all():  # a finite sum:
            raise ValidationError(f"x must be finite, got {x.tolist()}")  # no inf, no NaN
        t = target if isinstance(target, np.ndarray) else np.asarray(target, dtype=float)
        key = t.tolist()
        if key == self._target_key:
            return x, self._target
        t = np.asarray(t, dtype=float)
        if t.shape == (3,):
            tgt = np.zeros(4)
            tgt[:3] = t
        elif t.shape == (4,):
            tgt = t.copy()
        else:
            raise ValidationError(f"target must have shape (3,) or (4,), got {t.shape}")
        if not np.isfinite(tgt).all():
            raise ValidationError(f"target must be finite, got {t.tolist()}")
        self._target_key, self._target = key, tgt
        return x, tgt

    def solve(
        self,
        x: np.ndarray,
        target: np.ndarray | Reference = _ORIGIN,
        disturbance: np.ndarray | None = None,
        applied: np.ndarray | None = None,
        interval: float | None = None,
        latency: Latency | None = None,
    ) -> MpcSolution:
        """One receding-horizon step: plan from state ``x`` toward ``target``.

        x: (12,) current (measured) state, SI units. target: (3,) position (m) or (4,)
        position + yaw (rad), held over the horizon; or a :class:`Reference` with at least
        N + 1 entries (r_0 for the current state .. r_N; extra entries are ignored), whose
        error is penalised at every predicted step (eq. 8) with its velocity / acceleration
        feed-forward; the model is linearised at the heading of r_0.
        disturbance: (3,) world-frame force (N) to plan with, overriding the estimate.
        applied: (4,) input actually applied over the period that ended at ``x``, for the
        estimator (offset-free mode; default: this MPC's previous answer).
        interval: time (s) since the previous measurement, over which ``applied`` was held:
        the estimator propagates by it (odometry at any rate, docs/maths.md §11.4; None: one
        period T, as the paper's fixed-rate loop).
        latency: age (s) of ``x`` when the command takes effect (odometry age + compute time):
        the plan starts from x predicted that far ahead on the hover model with ``applied``
        held and d̂ (latency compensation, docs/maths.md §11.4; None or 0: from x itself); or
        the inputs the vehicle flies that age on, (duration s, u (4,)) segments in time order
        (the commands already sent: ``SentCommands.segments``), predicted over in turn.
        Returns the applied input U_0 = Ue + dU_ref,0 - Kcl dX0 + g_0* and the plan (see
        MpcSolution). Raises ValidationError (a ValueError) on bad shapes or non-finite values.

        Paper mode (options.offset_free False, no disturbance given) with a fixed target is
        the paper's MPC exactly; otherwise a tracking step (docs/maths.md §11).
        """
        t0 = time.perf_counter()
        ref = None
        if isinstance(target, Reference):
            ref = self._check_reference(target)
            x, tgt = self._check_inputs(x, ref.target(0))
        else:
            x, tgt = self._check_inputs(x, target)
        return self._step(x, tgt, ref, disturbance, applied, t0, interval, latency)

    def _step(self, x: np.ndarray, tgt: np.ndarray, ref: Reference | None,
              disturbance: np.ndarray | None, applied: np.ndarray | None,
              t0: float, interval: float | None = None,
              latency: Latency | None = None) -> MpcSolution:
        """:meth:`solve` after validation: x (12,) finite, tgt (4,) finite and owned by the
        step (never changed afterwards), ref checked. For trusted loops (``run_episode``)."""
        if tgt[3] != self._yaw:
            self._yaw = float(tgt[3])
            self._formulation = self._build(self.q, self.r, self._yaw)
        form = self._formulation
        d = self._offset.disturbance(x, disturbance, applied, self._yaw, interval)
        if latency:
            x = self._predicted(x, applied, latency)
        if ref is None and (d is None or not any(d.tolist())):  # d̂ = 0: the paper's step (floats: cheaper)
            sol = form.solve_regulation(self.error_state(x, tgt), tgt, t0)
        else:
            d = np.zeros(3) if d is None else d
            sol = form.solve_tracking(self._tracker.tracking(x, tgt, ref, d, form.setup), d, t0)
        self._offset.record(sol.u)
        return sol

    def _check_reference(self, ref: Reference) -> Reference:
        """``ref`` cut to N + 1 entries; raises ValidationError when it has fewer."""
        if ref.steps < self.horizon:
            raise ValidationError(
                f"reference has {ref.steps + 1} entries, the horizon needs {self.horizon + 1}")
        if ref.steps == self.horizon:
            return ref
        n1 = self.horizon + 1
        return Reference(ref.positions[:n1], ref.yaw[:n1],
                         None if ref.velocities is None else ref.velocities[:n1],
                         None if ref.accelerations is None else ref.accelerations[:n1])
