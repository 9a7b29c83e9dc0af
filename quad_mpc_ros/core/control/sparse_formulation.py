# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The stage-wise (sparse) formulation of the dual-mode MPC's QP (docs/maths.md §13).

:class:`SparseFormulation` implements :class:`~.mpc_types.Formulation` on
:class:`~.sparse.StageWiseMpc`: the predicted states stay unknowns, the unconstrained solve is a
Riccati recursion and the bounds of eq. 12 are handled by an active set on top, so set-up and
step cost grow linearly with the horizon N. The QP is the condensed one's with the unknowns
changed by an invertible map (docs/maths.md §13), so both formulations have the same optimum:
same inputs, plans and costs to rounding (test/test_mpc_formulations.py). Chosen by
``MpcOptions(formulation="sparse")`` (or "auto" for a long horizon, :data:`~.mpc_types.AUTO_SPARSE_HORIZON`).
"""
from __future__ import annotations

import math
import time

import numpy as np

from .mpc_types import MpcOptions, MpcSetup, MpcSolution, Tracking
from .sparse import StageWiseMpc


def _finite(v: np.ndarray) -> bool:
    """Whether every entry of the small vector v is finite (a finite sum has no inf or NaN)."""
    return math.isfinite(sum(v.tolist())) or bool(np.isfinite(v).all())


class SparseFormulation:
    """The stage-wise QP (module doc) of one :class:`~.mpc_types.MpcSetup`, step by step.

    setup: the weight set, model, gain and terminal weight; options: penalties, fast path (the
    QP back-end option is the condensed form's: the stage-wise active set always uses DAQP on
    its small QPs). Raises WeightsError when the weights make a stage Hessian singular,
    ValidationError for a zero quadratic soft penalty, BackendUnavailableError without daqp.
    """

    def __init__(self, setup: MpcSetup, options: MpcOptions) -> None:
        self.setup, self.options = setup, options
        lim = setup.params.limits
        self.stage = StageWiseMpc(
            setup.a, setup.b, setup.k, setup.p, setup.q, setup.r, setup.horizon, lim,
            setup.params.hover_thrust, soft_penalty_linear=options.soft_penalty_linear,
            soft_penalty_quadratic=options.soft_penalty_quadratic)
        self._n, self._lim = setup.horizon, lim
        self._ue, self._q, self._r = setup.ue, setup.q, setup.r
        self._phi = setup.a - setup.b @ setup.k  # closed loop of the stabilising law (eq. 9)

    def prepare(self) -> None:
        """Nothing to set up ahead: the Riccati factor is built with the formulation and the
        row responses are cached as the steps need them."""

    def reset(self) -> None:
        """Forget the previous step's working set (the next QP starts cold)."""
        self.stage.reset()

    # ------------------------------------------------------------------ paper step
    def solve_regulation(self, dx0: np.ndarray, target: np.ndarray, t0: float) -> MpcSolution:
        """The paper's step (docs/maths.md §5): dx0 (12,) error to the fixed target (4,)."""
        plan = self.stage.solve(dx0, fast_path=self.options.fast_path)
        if not plan.ok:
            return self._fallback(dx0, None, None, target, None, plan.status, plan.iterations, t0)
        u = self._ue + plan.v0
        u[0] = min(max(u[0], self._lim.u1_min), self._lim.u1_max)  # tolerance only: bound is hard
        if not _finite(u):
            return self._fallback(dx0, None, None, target, None, "non-finite input",
                                  plan.iterations, t0)
        ue, q, r = self._ue, self._q, self._r

        def lazy() -> dict:
            states = plan.e.copy()
            states[:, 0:3] += target[0:3]  # error -> absolute (position and yaw by the target)
            states[:, 5] += target[3]
            du = u - ue
            return {"g": plan.g, "predicted_states": states, "predicted_inputs": ue + plan.v,
                    "stage_cost": float(dx0 @ (q * dx0) + du @ (r * du)), "cost": plan.cost}

        return MpcSolution(u, plan.status, plan.method, plan.iterations,
                           time.perf_counter() - t0, plan=lazy)

    # ------------------------------------------------------------------ tracking step
    def solve_tracking(self, tracking: Tracking, d: np.ndarray, t0: float) -> MpcSolution:
        """Step toward the steady-state target or along a reference with d (3,) held: the
        errors (e, v) of ``tracking`` with affine term C; the bounds of eq. 12 on the absolute
        U1 and angles (offsets dU_ref, X_ref), the yaw bound on the yaw error."""
        tr, n = tracking, self._n
        c = None if tr.c is None else tr.c.reshape(n, 12)
        plan = self.stage.solve(tr.e0, c=c, u1_ref=tr.r_inputs[:, 0], x_ref=tr.r_states[1:],
                                fast_path=self.options.fast_path)
        dist = np.array(d, dtype=float)
        if not plan.ok:
            return self._fallback(tr.e0, c, tr, None, dist, plan.status, plan.iterations, t0)
        u = self._ue + tr.input0 + plan.v0
        u[0] = min(max(u[0], self._lim.u1_min), self._lim.u1_max)  # tolerance only: bound is hard
        if not _finite(u):
            return self._fallback(tr.e0, c, tr, None, dist, "non-finite input",
                                  plan.iterations, t0)
        ue, q, r = self._ue, self._q, self._r

        def lazy() -> dict:
            v0 = u - ue - tr.input0
            return {"g": plan.g, "predicted_states": tr.r_states[1:] + plan.e,
                    "predicted_inputs": ue + tr.r_inputs + plan.v,
                    "stage_cost": float(tr.e0 @ (q * tr.e0) + v0 @ (r * v0)), "cost": plan.cost}

        return MpcSolution(u, plan.status, plan.method, plan.iterations,
                           time.perf_counter() - t0, dist, plan=lazy)

    # ------------------------------------------------------------------ fallback
    def _law_plan(self, e0: np.ndarray, c: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(e (N, 12) e_1..e_N, v (N, 4) v_0..v_{N-1}) under the stabilising law alone (g = 0):
        v_k = -K e_k, e_{k+1} = (A - B K) e_k + c_k (eq. 9). O(N)."""
        n, k = self._n, self.setup.k
        e, v = np.empty((n, 12)), np.empty((n, 4))
        prev = e0
        for i in range(n):
            v[i] = -(k @ prev)
            prev = self._phi @ prev + (0.0 if c is None else c[i])
            e[i] = prev
        return e, v

    def _fallback(self, e0: np.ndarray, c: np.ndarray | None, tr: Tracking | None,
                  target: np.ndarray | None, d: np.ndarray | None, reason: str, iters: int,
                  t0: float) -> MpcSolution:
        """Stabilising law with U1 clipped to its bounds (docs/maths.md §5 failure mode), around
        the reference of ``tr`` (tracking step) or at the fixed ``target`` (paper step)."""
        lim, ue = self._lim, self._ue
        ref_u = np.zeros((self._n, 4)) if tr is None else tr.r_inputs
        u = ue + ref_u[0] - self.setup.k @ e0
        u[0] = min(max(u[0], lim.u1_min), lim.u1_max)
        if not np.all(np.isfinite(u)):  # cannot happen for finite e0; keep the guarantee anyway
            u = ue.copy()
        e, v = self._law_plan(e0, c)
        if tr is None:
            assert target is not None  # paper step
            states = e.copy()
            states[:, 0:3] += target[0:3]
            states[:, 5] += target[3]
        else:
            states = tr.r_states[1:] + e
        finite = bool(np.isfinite(e).all() and np.isfinite(v).all())
        cost = float(np.sum(e * e * self._q) + e[-1] @ self.setup.p @ e[-1]
                     + np.sum(v * v * self._r)) if finite else 0.0
        v0 = u - ue - ref_u[0]
        return MpcSolution(
            u=u, g=np.zeros((self._n, 4)), predicted_states=states,
            predicted_inputs=ue + ref_u + v, status=f"fallback: {reason}", method="fallback",
            iterations=iters, solve_time=time.perf_counter() - t0,
            stage_cost=float(e0 @ (self._q * e0) + v0 @ (self._r * v0)), cost=cost,
            disturbance=d)

