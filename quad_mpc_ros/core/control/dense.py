# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The dense (condensed) formulation of the dual-mode MPC's QP (eqs. 8-12, docs/maths.md §5).

:class:`DenseFormulation` implements :class:`~.mpc_types.Formulation` with the condensed QP of
:mod:`.condensed`: the unknowns are the perturbations G (4N) only, the Hessian H is set up once
per weight set and each step updates only the linear term and the bounds (warm-started from the
shifted previous plan).

Constraints (eq. 12): U1 in [u1_min, u1_max] on every predicted input (hard); |phi|, |theta|,
|yaw error| <= angle_max and |rates| <= rate_max on every predicted state (soft:
docs/maths.md §5). The QP with hard state bounds is tried first; only when it is infeasible is
the soft QP solved, with one non-negative slack per bounded quantity (6 slacks, each bounding
that quantity's worst violation over the horizon), an exact L1 penalty and a small quadratic
term. With an exact penalty both have the same optimum whenever the hard QP is feasible.

Fast path: the cost is strictly convex, so when the unconstrained optimum -H^-1 F dX0 satisfies
every bound it *is* the QP optimum (with zero slack). This is checked exactly on precomposed
maps and, when true, no iterative solve is needed (the usual case near the target).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .condensed import (
    BOUNDED_IDX, HARD_TOL, YAW_QUANTITY, BoundedRows, CondensedCost, OffsetMaps, Prediction,
    StepMaps, bounded_rows, closed_form_maps, condensed_cost, offset_maps, prediction_matrices,
    step_maps, unconstrained_map,
)
from .mpc_types import MpcOptions, MpcSetup, MpcSolution, Tracking
from .qp import QpBackend, make_backend

_Offsets = tuple[np.ndarray, np.ndarray]  # (U1 rows, bounded-state rows) at G = 0


@dataclass(frozen=True, eq=False)
class DenseProblem:
    """Matrices of the condensed QP for one :class:`~.mpc_types.MpcSetup` (never changed).

    sx (12N, 12), sg (12N, 4N): dX_{1..N} = sx dX0 + sg G; ux (4N, 12), ug (4N, 4N):
    dU_{0..N-1} = ux dX0 + ug G; h (4N, 4N), f (4N, 12), w (12, 12): eq. 8's Hessian, linear
    and constant term maps; m_unc (4N, 12): unconstrained optimum G* = M dX0; cu (N, 4N), cux
    (N, 12): U1 rows; cs (B, 4N), csx (B, 12): bounded-state rows; bound (B,): their bounds
    (rad, rad/s); quantity (B,): index into BOUNDED_IDX of each row; cf_check, cf_plan,
    cf_cost: :func:`~.condensed.closed_form_maps`; maps: :class:`~.condensed.StepMaps`;
    pred, cost_parts, rows: the parts they were built from (for the offset maps).
    """

    sx: np.ndarray
    sg: np.ndarray
    ux: np.ndarray
    ug: np.ndarray
    h: np.ndarray
    f: np.ndarray
    w: np.ndarray
    m_unc: np.ndarray
    cu: np.ndarray
    cux: np.ndarray
    cs: np.ndarray
    csx: np.ndarray
    bound: np.ndarray
    quantity: np.ndarray
    cf_check: np.ndarray
    cf_plan: np.ndarray
    cf_cost: np.ndarray
    maps: StepMaps
    pred: Prediction
    cost_parts: CondensedCost
    rows: BoundedRows


def build_problem(setup: MpcSetup) -> DenseProblem:
    """The :class:`DenseProblem` of ``setup``; raises WeightsError for a singular Hessian."""
    n, lim = setup.horizon, setup.params.limits
    pred = prediction_matrices(setup.a - setup.b @ setup.k, setup.b, setup.k, n)  # eqs. 9, 11
    cost = condensed_cost(pred, setup.q, setup.r, setup.p, n)  # eq. 8
    m_unc = unconstrained_map(cost.h, cost.f, cost.chol)
    rows = bounded_rows(pred, lim, n)  # eq. 12
    cf = closed_form_maps(pred, cost, rows, m_unc)
    return DenseProblem(
        sx=pred.sx, sg=pred.sg, ux=pred.ux, ug=pred.ug, h=cost.h, f=cost.f, w=cost.w,
        m_unc=m_unc, cu=rows.cu, cux=rows.cux, cs=rows.cs, csx=rows.csx, bound=rows.bound,
        quantity=rows.quantity, cf_check=cf[0], cf_plan=cf[1], cf_cost=cf[2],
        maps=step_maps(pred, rows, cf[0], cf[1], lim, setup.params.hover_thrust, n),
        pred=pred, cost_parts=cost, rows=rows,
    )


def _finite(v: np.ndarray) -> bool:
    """Whether every entry of the small vector v is finite: a finite sum of its floats has no
    inf or NaN (cheaper than isfinite and its reduction); a sum that overflows is checked
    entry by entry."""
    return math.isfinite(sum(v.tolist())) or bool(np.isfinite(v).all())


def _plan_dict(g: np.ndarray, du: np.ndarray, dx: np.ndarray, dx0: np.ndarray,
               target: np.ndarray, u: np.ndarray, ue: np.ndarray, q: np.ndarray,
               r: np.ndarray, cost: float, n: int) -> dict:
    """The on-demand fields of an :class:`MpcSolution` (paper step): g (4N,), du (4N,)
    dU_0..N-1, dx (12N,) dX_1..N, dX0 (12,), target (4,), applied u (4,), Ue, Q, R, plan cost."""
    states = dx.reshape(n, 12).copy()
    states[:, 0:3] += target[0:3]  # error -> absolute (position and yaw offset by the target)
    states[:, 5] += target[3]
    du_u = u - ue
    return {"g": g.reshape(n, 4).copy(), "predicted_states": states,
            "predicted_inputs": ue + du.reshape(n, 4),
            "stage_cost": float(dx0 @ (q * dx0) + du_u @ (r * du_u)), "cost": cost}


def _absolute(dx: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Error states (..., 12) -> absolute states (position and yaw offset by the target (4,))."""
    out = dx.copy()
    out[..., 0:3] += target[0:3]
    out[..., 5] += target[3]
    return out


class DenseFormulation:
    """The condensed QP (module doc) of one :class:`~.mpc_types.MpcSetup`, step by step.

    setup: the weight set, model, gain and terminal weight; options: solver, penalties, fast
    path. Raises WeightsError when the weights make the Hessian singular. The QP back-ends are
    set up at the first constrained step (or :meth:`prepare`): most steps need only the closed
    form; the offset maps at the first reference step (paper mode never pays for them).
    """

    def __init__(self, setup: MpcSetup, options: MpcOptions) -> None:
        self.setup, self.options = setup, options
        self.problem = build_problem(setup)
        self._n, self._lim = setup.horizon, setup.params.limits
        self._ue, self._q, self._r = setup.ue, setup.q, setup.r
        self._prev_g: np.ndarray | MpcSolution | None = None  # warm start: a G or a plan
        self._hard: QpBackend | None = None  # QP back-end, hard state bounds
        self._soft: QpBackend | None = None  # QP back-end with slacks (rarely needed)
        self._offsets: OffsetMaps | None = None  # reference / disturbance maps
        self._yaw_rows = self.problem.rows.quantity == YAW_QUANTITY  # bounded rows of the yaw

    # ------------------------------------------------------------------ set-up
    def prepare(self) -> None:
        """Set the hard-bound QP back-end up now (factorisation, allocation; a few ms)."""
        if self._hard is None:
            prob = self.problem
            self._hard = make_backend(self.options.solver, prob.h, np.vstack([prob.cu, prob.cs]),
                                      self.options.qp)

    def reset(self) -> None:
        """Forget the previous plan and the QP back-ends (warm start, active set)."""
        self._prev_g = None
        self._hard = None
        self._soft = None

    def _offset_maps(self) -> OffsetMaps:
        """The :class:`~.condensed.OffsetMaps` of this weight set (built at first use)."""
        if self._offsets is None:
            prob = self.problem
            self._offsets = offset_maps(prob.pred, prob.cost_parts, prob.rows, self._n)
        return self._offsets

    def _soft_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, A) of the soft QP over z = [G (4N), s (6)]: one slack per bounded quantity."""
        prob, n, ns = self.problem, self._n, len(BOUNDED_IDX)
        h = scipy.linalg.block_diag(prob.h, 2.0 * self.options.soft_penalty_quadratic * np.eye(ns))
        slack_map = np.eye(ns)[prob.quantity]  # row (k, i) -> slack i
        a = np.vstack(
            [
                np.hstack([prob.cu, np.zeros((n, ns))]),
                np.hstack([prob.cs, -slack_map]),  # upper bounds: cs G - s <= b - offset
                np.hstack([prob.cs, slack_map]),  # lower bounds: cs G + s >= -b - offset
                np.hstack([np.zeros((ns, 4 * n)), np.eye(ns)]),  # s >= 0
            ]
        )
        return h, a

    # ------------------------------------------------------------------ paper step
    def solve_regulation(self, dx0: np.ndarray, target: np.ndarray, t0: float) -> MpcSolution:
        """The paper's step (docs/maths.md §5): dx0 (12,) error to the fixed target (4,)."""
        if self.options.fast_path:
            maps = self.problem.maps
            w = maps.cf_step @ dx0  # [dU_0; U1 - Ue1; bounded states] at G = M dX0
            if self._within_bounds(w[4:] + maps.cf_add):  # every bound holds: the QP optimum
                return self._closed_form_solution(dx0, target, w[:4], t0)
        g, status, iters = self._solve_qp(dx0)
        if g is None or not (math.isfinite(g.sum()) or np.isfinite(g).all()):  # finite sum: no inf/NaN
            return self._fallback(dx0, target, status, iters, t0)
        return self._make_solution(dx0, target, g, status, "qp", iters, t0)

    def feasible(self, dx0: np.ndarray, g: np.ndarray) -> bool:
        """True when perturbations G (4N,) satisfy every input and state bound exactly."""
        prob, lim = self.problem, self._lim
        u1 = self._ue[0] + prob.cu @ g + prob.cux @ dx0
        if u1.min() < lim.u1_min or u1.max() > lim.u1_max:
            return False
        return bool(np.all(np.abs(prob.cs @ g + prob.csx @ dx0) <= prob.bound))

    def _closed_form_solution(self, dx0: np.ndarray, target: np.ndarray, du0: np.ndarray,
                              t0: float) -> MpcSolution:
        """Solution of a closed-form step; du0 (4,) = dU_0 at G = M dX0. The plan (g, predicted
        states and inputs, costs) is computed when first read."""
        prob, lim, n = self.problem, self._lim, self._n
        u = self._ue + du0
        u[0] = min(max(u[0], lim.u1_min), lim.u1_max)  # solver tolerance only; bound is hard
        if not _finite(u):
            return self._fallback(dx0, target, "non-finite input", 0, t0)
        ue, q, r = self._ue, self._q, self._r

        def plan() -> dict:
            full = prob.cf_plan @ dx0  # [dU; dX_1..N] (eqs. 9-11)
            return _plan_dict(prob.cf_check[:4 * n] @ dx0, full[:4 * n], full[4 * n:], dx0,
                              target, u, ue, q, r, float(dx0 @ prob.cf_cost @ dx0), n)

        sol = MpcSolution(u, "closed_form", "closed_form", 0, time.perf_counter() - t0,
                          plan=plan)
        self._prev_g = sol  # its g is the warm start of a following QP step (when one needs it)
        return sol

    def _make_solution(self, dx0: np.ndarray, target: np.ndarray, g: np.ndarray, status: str,
                       method: str, iters: int, t0: float) -> MpcSolution:
        """Solution for perturbations g (4N,) of a QP step; the plan is computed when read."""
        prob, lim, n = self.problem, self._lim, self._n
        maps = prob.maps
        u = self._ue + (maps.ux0 @ dx0 + maps.ug0 @ g)  # dU_0 rows of eqs. 10-11
        u[0] = min(max(u[0], lim.u1_min), lim.u1_max)  # solver tolerance only; bound is hard
        if not _finite(u):
            return self._fallback(dx0, target, "non-finite input", iters, t0)
        self._prev_g = g
        ue, q, r = self._ue, self._q, self._r

        def plan() -> dict:
            du = prob.ux @ dx0 + prob.ug @ g
            cost = float(0.5 * g @ prob.h @ g + (prob.f @ dx0) @ g + dx0 @ prob.w @ dx0)
            return _plan_dict(g, du, prob.sx @ dx0 + prob.sg @ g, dx0, target, u, ue, q, r,
                              cost, n)

        return MpcSolution(u, status, method, iters, time.perf_counter() - t0, plan=plan)

    def _fallback(self, dx0: np.ndarray, target: np.ndarray, reason: str, iters: int,
                  t0: float) -> MpcSolution:
        """Stabilising law with U1 clipped to its bounds (docs/maths.md §5 failure mode)."""
        prob, lim, n = self.problem, self._lim, self._n
        u = self._ue - self.setup.k @ dx0
        u[0] = min(max(u[0], lim.u1_min), lim.u1_max)
        if not np.all(np.isfinite(u)):  # cannot happen for finite dX0; keep the guarantee anyway
            u = self._ue.copy()
        self._prev_g = None
        # prediction under the pure law (g = 0)
        dx_pred = (prob.sx @ dx0).reshape(n, 12)
        du = (prob.ux @ dx0).reshape(n, 4)
        du_u = u - self._ue
        return MpcSolution(
            u=u, g=np.zeros((n, 4)), predicted_states=_absolute(dx_pred, target),
            predicted_inputs=self._ue + du, status=f"fallback: {reason}", method="fallback",
            iterations=iters, solve_time=time.perf_counter() - t0,
            stage_cost=float(dx0 @ (self._q * dx0) + du_u @ (self._r * du_u)),
            cost=float(dx0 @ prob.w @ dx0),
        )

    # ------------------------------------------------------------------ tracking step
    def solve_tracking(self, tracking: Tracking, d: np.ndarray, t0: float) -> MpcSolution:
        """Step toward the steady-state target or along a reference, with d (3,) held.

        eq. 8 on the errors (e, v) of ``tracking`` has the same Hessian as the paper's QP and a
        linear term F e0 + Fc C; the bounds of eq. 12 apply to the absolute U1 and angles
        (offsets dU_ref, X_ref), the yaw bound to the yaw error as in paper mode.
        """
        prob, ng, tr = self.problem, 4 * self._n, tracking
        reach, steady = prob.maps.reach, tr.steady  # steady: None for a reference
        if (self.options.fast_path and steady is not None and reach is not None
                and reach.holds(tr.e0, *steady)):  # surely feasible: the rows need no check
            return self._closed_form_shifted(tr, reach.u0 @ tr.e0, t0, d)
        u1_ref = tr.r_inputs[:, 0]
        s_ref = tr.r_states[1:].reshape(-1)[prob.rows.sel]
        s_ref[self._yaw_rows] = 0.0  # yaw: its error (s_ref is a fresh copy)
        om = None if tr.c is None else self._offset_maps()
        if self.options.fast_path and om is None:  # a fixed target: the paper step's maps
            w = prob.maps.cf_step @ tr.e0  # [v_0; v_k,0 = U1 - Ue1 - dU_ref,k; bounded e_k]
            if self._step_feasible(w, u1_ref, s_ref):
                return self._closed_form_shifted(tr, w[:4], t0, d)
        elif self.options.fast_path and om is not None and tr.c is not None:  # a reference
            closed = prob.cf_check @ tr.e0 + om.check_c @ tr.c
            if self._shifted_feasible(closed, u1_ref, s_ref):
                plan = prob.cf_plan @ tr.e0 + om.plan_c @ tr.c
                return self._shifted_solution(tr, closed[:ng], plan, "closed_form",
                                              "closed_form", 0, t0, d)
        qg = prob.f @ tr.e0
        u1_off = prob.cux @ tr.e0 + u1_ref
        s_off = prob.csx @ tr.e0 + s_ref
        if om is not None:
            qg = qg + om.fc @ tr.c
            u1_off = u1_off + om.cuc @ tr.c
            s_off = s_off + om.csc @ tr.c
        g, status, iters = self._solve_qp(tr.e0, qg, (u1_off, s_off))
        if g is None or not np.all(np.isfinite(g)):
            return self._shifted_fallback(tr, status, iters, t0, d)
        plan = np.concatenate([prob.ux @ tr.e0 + prob.ug @ g, prob.sx @ tr.e0 + prob.sg @ g])
        if om is not None:
            plan = plan + np.concatenate([om.uc @ tr.c, om.sc @ tr.c])
        return self._shifted_solution(tr, g, plan, status, "qp", iters, t0, d)

    def _step_feasible(self, w: np.ndarray, u1_ref: np.ndarray, s_ref: np.ndarray) -> bool:
        """Whether the unconstrained optimum toward a fixed target meets every bound, from
        ``w`` = cf_step e0: its U1 rows shifted by the reference's thrust offsets u1_ref (N,),
        its angle rows by the reference's angles s_ref (B,) (eq. 12 row by row, as the paper
        step's check)."""
        n = self._n
        y = w[4:] + self.problem.maps.cf_add
        y[:n] += u1_ref
        y[n:] += s_ref
        return self._within_bounds(y)

    def _within_bounds(self, y: np.ndarray) -> bool:
        """Eq. 12 row by row on the closed form's (N + B,) [absolute U1; bounded states]:
        cf_lo <= y <= cf_hi everywhere."""
        maps = self.problem.maps
        return bool(np.count_nonzero((maps.cf_lo <= y) & (y <= maps.cf_hi)) == len(y))

    def _closed_form_shifted(self, tr: Tracking, v0: np.ndarray, t0: float,
                             d: np.ndarray) -> MpcSolution:
        """The closed-form step toward a fixed target: u from v0 (4,) = v_0 at G = M e0; the
        perturbations and the plan ([v; e] = cf_plan e0, eqs. 9-11) when first read, as the
        paper's closed-form step."""
        n, prob = self._n, self.problem
        u = self._tracking_input(tr, v0)
        if not _finite(u):
            return self._shifted_fallback(tr, "non-finite input", 0, t0, d)
        u_sent, e0 = u.copy(), tr.e0  # the caller owns u

        def lazy() -> dict:
            return self._shifted_plan(tr, prob.cf_check[:4 * n] @ e0, prob.cf_plan @ e0, u_sent)

        sol = MpcSolution(u, "closed_form", "closed_form", 0, time.perf_counter() - t0,
                          np.array(d, dtype=float), plan=lazy)
        self._prev_g = sol  # its g is the warm start of a following QP step (when one needs it)
        return sol

    def _shifted_feasible(self, closed: np.ndarray, u1_ref: np.ndarray,
                          s_ref: np.ndarray) -> bool:
        """Whether the unconstrained optimum meets every bound, from ``closed`` = cf_check e0
        (+ check_c C), on absolute U1 (offsets u1_ref (N,)) and angles (offsets s_ref (B,))."""
        ng, n, lim = 4 * self._n, self._n, self._lim
        u1 = self._ue[0] + u1_ref + closed[ng:ng + n]
        if u1.min() < lim.u1_min or u1.max() > lim.u1_max:
            return False
        return bool((np.abs(s_ref + closed[ng + n:]) <= self.problem.bound).all())

    def _plan_cost(self, e: np.ndarray, v: np.ndarray) -> float:
        """eq. 8 of a plan: e (N, 12) errors e_1..e_N, v (N, 4) input errors v_0..v_{N-1}."""
        p = self.setup.p
        return float(np.sum(e * e * self._q) + e[-1] @ p @ e[-1] + np.sum(v * v * self._r))

    def _shifted_solution(self, tr: Tracking, g: np.ndarray, plan: np.ndarray, status: str,
                          method: str, iters: int, t0: float, d: np.ndarray) -> MpcSolution:
        """Solution from perturbations g (4N,) and plan [v_0..v_{N-1}; e_1..e_N]. Only u is
        computed now; the plan's arrays and costs when first read (MpcSolution), from the same
        expressions."""
        u = self._tracking_input(tr, plan[0:4])  # row 0 of the predicted inputs ue + r_inputs + v
        if not _finite(u) or not (math.isfinite(plan.sum()) or np.isfinite(plan).all()):
            return self._shifted_fallback(tr, "non-finite input", iters, t0, d)
        self._prev_g = g
        u_sent = u.copy()  # the caller owns u
        return MpcSolution(u, status, method, iters, time.perf_counter() - t0,
                           np.array(d, dtype=float),
                           plan=lambda: self._shifted_plan(tr, g, plan, u_sent))

    def _tracking_input(self, tr: Tracking, v0: np.ndarray) -> np.ndarray:
        """The input sent toward a reference: u = Ue + dU_ref,0 + v_0 (4,), a new array, its
        U1 clipped to the bounds (only solver tolerance can pass them; the bound is hard)."""
        lim = self._lim
        u = self._ue + tr.input0 + v0
        u[0] = min(max(u[0], lim.u1_min), lim.u1_max)
        return u

    def _shifted_plan(self, tr: Tracking, g: np.ndarray, plan: np.ndarray, u: np.ndarray) -> dict:
        """The plan's arrays and costs (MpcSolution's lazy fields) of perturbations g (4N,) and
        plan [v_0..v_{N-1}; e_1..e_N], for the input u (4,) sent."""
        n, ue = self._n, self._ue
        v = plan[:4 * n].reshape(n, 4)
        e = plan[4 * n:].reshape(n, 12)
        v0 = u - ue - tr.input0
        return {"g": g.reshape(n, 4).copy(), "predicted_states": tr.r_states[1:] + e,
                "predicted_inputs": ue + tr.r_inputs + v,
                "stage_cost": float(tr.e0 @ (self._q * tr.e0) + v0 @ (self._r * v0)),
                "cost": self._plan_cost(e, v)}

    def _shifted_fallback(self, tr: Tracking, reason: str, iters: int, t0: float,
                          d: np.ndarray) -> MpcSolution:
        """Stabilising law around the reference, U1 clipped (docs/maths.md §5 failure mode)."""
        n, prob = self._n, self.problem
        u = self._tracking_input(tr, -(self.setup.k @ tr.e0))  # x - y == x + (-y), bit for bit
        if not np.all(np.isfinite(u)):
            u = self._ue.copy()
        self._prev_g = None
        e = prob.sx @ tr.e0
        v = prob.ux @ tr.e0
        if tr.c is not None:
            om = self._offset_maps()
            e, v = e + om.sc @ tr.c, v + om.uc @ tr.c
        e, v = e.reshape(n, 12), v.reshape(n, 4)
        v0 = u - self._ue - tr.input0
        cost = self._plan_cost(e, v) if np.isfinite(e).all() and np.isfinite(v).all() else 0.0
        return MpcSolution(
            u=u, g=np.zeros((n, 4)), predicted_states=tr.r_states[1:] + e,
            predicted_inputs=self._ue + tr.r_inputs + v, status=f"fallback: {reason}",
            method="fallback", iterations=iters, solve_time=time.perf_counter() - t0,
            stage_cost=float(tr.e0 @ (self._q * tr.e0) + v0 @ (self._r * v0)), cost=cost,
            disturbance=np.array(d, dtype=float),
        )

    # ------------------------------------------------------------------ the QP
    def _warm_start(self) -> np.ndarray | None:
        """(4N,) shifted previous plan (the law takes over at the end), or None."""
        prev = self._prev_g
        if prev is None:
            return None
        g = prev.g.reshape(-1) if isinstance(prev, MpcSolution) else prev
        return np.concatenate([g[4:], np.zeros(4)])

    def _hard_bounds(self, dx0: np.ndarray, offsets: _Offsets | None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lo, hi, s_off) of the hard QP rows [U1; bounded states] for error dx0 (12,), from
        the preallocated constant parts (s_off: the bounded-state rows at G = 0). offsets:
        (U1 rows, bounded-state rows) at G = 0 when not cux dX0, csx dX0."""
        prob, n = self.problem, self._n
        maps = prob.maps
        if offsets is None:
            off = np.empty(len(maps.qp_lo))
            np.dot(prob.cux, dx0, out=off[:n])
            np.dot(prob.csx, dx0, out=off[n:])
        else:
            off = np.concatenate(offsets)
        return maps.qp_lo - off, maps.qp_hi - off, off[n:]

    def _soft_bounds(self, dx0: np.ndarray, offsets: _Offsets | None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the soft QP rows [U1; upper; lower; slacks] for error dx0 (12,);
        offsets as in :meth:`_hard_bounds` (reference / disturbance terms, docs/maths.md §11)."""
        prob, lim = self.problem, self._lim
        mg = self._ue[0]
        if offsets is None:
            u1_off = prob.cux @ dx0
            s_off = prob.csx @ dx0
        else:
            u1_off, s_off = offsets
        u_lo, u_hi = lim.u1_min - mg - u1_off, lim.u1_max - mg - u1_off
        ns = len(BOUNDED_IDX)
        inf = np.full(s_off.shape, np.inf)
        lo = np.concatenate([u_lo, -inf, -prob.bound - s_off, np.zeros(ns)])
        hi = np.concatenate([u_hi, prob.bound - s_off, inf, np.full(ns, np.inf)])
        return lo, hi

    def _within(self, dx0: np.ndarray, g: np.ndarray, tol: float = HARD_TOL,
                s_off: np.ndarray | None = None) -> bool:
        """Whether a back-end's hard-QP answer G really meets the state bounds (to ``tol``, in
        rad or rad/s: the solvers' own tolerance, far below anything that matters in flight).
        s_off: bounded-state rows at G = 0 when not csx dX0."""
        prob = self.problem
        off = prob.csx @ dx0 if s_off is None else s_off
        limit = prob.maps.bound_tol if tol == HARD_TOL else prob.bound + tol
        return np.count_nonzero(np.abs(prob.cs @ g + off) <= limit) == len(limit)

    def _solve_qp(self, dx0: np.ndarray, qg: np.ndarray | None = None,
                  offsets: _Offsets | None = None) -> tuple[np.ndarray | None, str, int]:
        """Constrained solve for error dx0 (12,); returns (G (4N,) or None, status, iterations).

        Two phases, one problem (module doc): hard state bounds first, the slack QP only when
        that is infeasible. qg: linear term when not F dX0; offsets: see :meth:`_hard_bounds`.
        """
        o = self.options
        ng, ns = 4 * self._n, len(BOUNDED_IDX)
        if qg is None:
            qg = self.problem.f @ dx0
        self.prepare()
        hard = self._hard
        assert hard is not None  # prepare() set it up
        warm = self._warm_start() if getattr(hard, "warm_starts", True) else None
        lo, hi, s_off = self._hard_bounds(dx0, offsets)
        trusted = getattr(hard, "solve_finite", None)  # hard bounds are finite
        if trusted is not None and self.problem.maps.hard_finite:
            res = trusted(qg, lo, hi)
        else:
            res = hard.solve(qg, lo, hi, warm)
        iters = res.iterations
        if res.ok and self._within(dx0, res.x, s_off=s_off):
            return res.x, res.status, iters
        if self._soft is None:
            self._soft = make_backend(o.solver, *self._soft_matrices(), o.qp)
        if warm is None:
            warm = self._warm_start()
        lo, hi = self._soft_bounds(dx0, offsets)
        q_soft = np.concatenate([qg, np.full(ns, o.soft_penalty_linear)])
        x0 = None if warm is None else np.concatenate([warm, np.zeros(ns)])
        res2 = self._soft.solve(q_soft, lo, hi, x0)
        iters += res2.iterations
        status = f"soft: {res2.status} (hard: {res.status})"
        if not res2.ok:
            return None, status, iters
        assert res2.x is not None  # ok: a usable optimum (QpResult)
        return res2.x[:ng], status, iters
