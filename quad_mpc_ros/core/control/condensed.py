# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The condensed QP of the dual-mode MPC: pure algebra on one weight set (eqs. 8, 9, 11, 12).

Coordinates are errors to the target: dX = X - X_target (position, wrapped yaw), dU = U - Ue,
Ue = [m g, 0, 0, 0]. The law dU_k = -Kcl dX_k + g_k (eq. 10) is expanded over the horizon N
(eqs. 9, 11: :func:`prediction_matrices`) so the cost (eq. 8: :func:`condensed_cost`) is a
quadratic in G = [g_0 ... g_{N-1}] (4N unknowns)::

    J(G) = 1/2 G' H G + (F dX0)' G + dX0' W dX0

The constraints of eq. 12 (:func:`bounded_rows`) are rows linear in G and dX0. Since the cost is
strictly convex, the unconstrained optimum G* = M dX0 (:func:`unconstrained_map`) is the QP's
optimum whenever it meets every bound; every quantity of such a step is then linear in dX0 and
its maps are composed once per weight set (:func:`closed_form_maps`, :func:`step_maps`). An
affine term C in the error dynamics (references and disturbances, docs/maths.md §11) enters
through :func:`offset_maps`.

Shapes: 12 states, 4 inputs, N steps, B bounded-state rows (at most 6N). Every function here is
deterministic numpy on its arguments (no state); :mod:`.dense` uses them per weight set.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import WeightsError
from ..model.params import Limits

#: Indices of the bounded state entries in dX: phi, theta, psi (angles), and their rates.
ANGLE_IDX = (3, 4, 5)
RATE_IDX = (9, 10, 11)
BOUNDED_IDX = ANGLE_IDX + RATE_IDX
#: Index into BOUNDED_IDX of the yaw row (its bound is on the yaw error, not the absolute yaw).
YAW_QUANTITY = BOUNDED_IDX.index(5)


#: OpenBLAS runs a matrix product on several threads above m k n = 65536 *
#: GEMM_MULTITHREAD_THRESHOLD (default 4): blocks of the set-up products stay below that.
_BLAS_SERIAL_MNK = 250_000


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for a (m, k) and b (k,) or (k, n); matrix products run in row blocks small
    enough that a threaded BLAS computes each block on the calling thread.

    The set-up products here are at most 4N x 12N x 4N: for them a threaded BLAS mostly waits
    for a free core (measured ~30x slower than one thread on a loaded 2-core machine).
    Matrix-vector products are passed through (measured no slower threaded at these sizes).
    """
    if b.ndim == 1:
        return a @ b
    m, k = a.shape
    rows = max(1, _BLAS_SERIAL_MNK // max(k * b.shape[1], 1))
    if rows >= m:
        return a @ b
    return np.concatenate([a[i:i + rows] @ b for i in range(0, m, rows)])


@dataclass(frozen=True)
class Prediction:
    """Condensed predictions over the horizon N under the law dU_k = -Kcl dX_k + g_k (eqs. 9-11).

    phi_pow: (N+1, 12, 12) Phi^0..Phi^N, Phi = A - B Kcl; sx (12N, 12), sg (12N, 4N):
    dX_{1..N} = sx dX0 + sg G; ux (4N, 12), ug (4N, 4N): dU_{0..N-1} = ux dX0 + ug G; k: Kcl.
    """

    phi_pow: np.ndarray
    sx: np.ndarray
    sg: np.ndarray
    ux: np.ndarray
    ug: np.ndarray
    k: np.ndarray


def prediction_matrices(phi: np.ndarray, b: np.ndarray, k: np.ndarray, n: int) -> Prediction:  # eqs. 9, 11
    """dX_k = Phi^k dX0 + sum_{j<k} Phi^{k-1-j} B g_j (k = 1..N), dU_k = -Kcl dX_k + g_k.

    phi: (12, 12) closed-loop matrix; b: (12, 4); k: (4, 12) Kcl; n: N. Every block of the
    prediction matrices is one of N small products (the powers of Phi, computed once), so they
    are filled blockwise (block Toeplitz, lower triangular) rather than by dense products of the
    stacked maps.
    """
    nx, nu = b.shape
    phi_pow = np.empty((n + 1, nx, nx))  # Phi^0 .. Phi^N
    phi_pow[0] = np.eye(nx)
    for i in range(n):
        phi_pow[i + 1] = phi @ phi_pow[i]
    phi_b = (phi_pow[:n] @ b).reshape(n * nx, nu)  # Phi^i B stacked, i = 0..N-1
    sx = phi_pow[1:].reshape(n * nx, nx).copy()
    sg = np.zeros((nx * n, nu * n))
    for j in range(n):  # column block j: Phi^{i-j} B in rows i >= j (state index i+1)
        sg[j * nx:, j * nu:(j + 1) * nu] = phi_b[:(n - j) * nx]
    # dU_0 = -K dX0 + g_0; dU_k = -K dX_k + g_k
    ux = -(k @ phi_pow[:n]).reshape(n * nu, nx)
    k_phi_b = (k @ phi_b.reshape(n, nx, nu)[: n - 1]).reshape((n - 1) * nu, nu)
    ug = np.eye(nu * n)
    for j in range(n - 1):  # rows i > j: -K Phi^{i-1-j} B
        ug[(j + 1) * nu:, j * nu:(j + 1) * nu] = -k_phi_b[:(n - 1 - j) * nu]
    return Prediction(phi_pow, sx, sg, ux, ug, k)


@dataclass(frozen=True)
class CondensedCost:
    """eq. 8 as a quadratic in G: J = 1/2 G' h G + (f dX0)' G + dX0' w dX0.

    h: (4N, 4N) Hessian; f: (4N, 12); w: (12, 12); qsg = Qbar sg (12N, 4N) and rug = Rbar ug
    (4N, 4N) are kept for the reference / disturbance terms; chol: Cholesky factor of h.
    """

    h: np.ndarray
    f: np.ndarray
    w: np.ndarray
    qsg: np.ndarray
    rug: np.ndarray
    chol: np.ndarray


def condensed_cost(pred: Prediction, q: np.ndarray, r: np.ndarray, p: np.ndarray,
                   n: int) -> CondensedCost:  # eq. 8
    """Hessian and linear-term maps of eq. 8 including the terminal weight P (12, 12).

    pred: the :class:`Prediction` of the weight set; q: (12,) Q diagonal; r: (4,) R diagonal;
    p: (12, 12) terminal weight; n: N. Qbar = blockdiag(Q, ..., Q, Q + P), Rbar =
    blockdiag(R, ..., R) are applied as row scalings (plus P on the last block) instead of dense
    12N x 12N products. Raises WeightsError (a ValueError) when H is not positive definite.
    """
    nx = pred.sx.shape[1]
    sx, sg, ux, ug = pred.sx, pred.sg, pred.ux, pred.ug
    q_rows, r_rows = np.tile(q, n)[:, None], np.tile(r, n)[:, None]
    qsg, qsx = q_rows * sg, q_rows * sx  # Qbar Sg, Qbar Sx
    qsg[-nx:] += p @ sg[-nx:]
    qsx[-nx:] += p @ sx[-nx:]
    rug, rux = r_rows * ug, r_rows * ux  # Rbar Ug, Rbar Ux
    h = 2.0 * (_dot(sg.T, qsg) + _dot(ug.T, rug))
    h = 0.5 * (h + h.T)
    f = 2.0 * (_dot(sg.T, qsx) + _dot(ug.T, rux))
    w = sx.T @ qsx + ux.T @ rux
    try:
        chol = np.linalg.cholesky(h)
    except np.linalg.LinAlgError:
        raise WeightsError(
            "weights make the QP Hessian singular (not positive definite): some input "
            "direction costs nothing over the horizon; raise the zero weights"
        ) from None
    return CondensedCost(h, f, w, qsg, rug, chol)


def _cho_solve(chol: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """H^-1 rhs (4N,) or (4N, m) for H = L L' (chol: L, (4N, 4N) lower) by two triangular
    solves (measured faster than scipy's cho_solve / potrs with a threaded OpenBLAS on a busy
    machine)."""
    return scipy.linalg.solve_triangular(
        chol.T, scipy.linalg.solve_triangular(chol, rhs, lower=True), lower=False
    )


def unconstrained_map(h: np.ndarray, f: np.ndarray, chol: np.ndarray | None = None) -> np.ndarray:
    """M (4N, 12): the unconstrained optimum of eq. 8 is G* = -H^-1 F dX0 = M dX0.

    h: (4N, 4N) Hessian, f: (4N, 12) linear-term map, chol: Cholesky factor of h (computed when
    not given).
    """
    if chol is None:
        chol = np.linalg.cholesky(h)
    return -_cho_solve(chol, f)


@dataclass(frozen=True)
class BoundedRows:
    """Rows of the eq. 12 constraints in G.

    cu (N, 4N), cux (N, 12): U1 - Ue1 at k = 0..N-1 = cu G + cux dX0. cs (B, 4N), csx (B, 12):
    the bounded states (angles, rates) that G can influence; sel (B,): their rows in dX_{1..N};
    bound (B,): their bounds; quantity (B,): index into BOUNDED_IDX of each row.
    """

    cu: np.ndarray
    cux: np.ndarray
    cs: np.ndarray
    csx: np.ndarray
    sel: np.ndarray
    bound: np.ndarray
    quantity: np.ndarray


def bounded_rows(pred: Prediction, lim: Limits, n: int) -> BoundedRows:  # eq. 12
    """U1 and bounded-state rows of the predictions for limits ``lim`` (rad, rad/s), horizon n.

    A predicted quantity the perturbations cannot influence (the angles at k = 1 depend only on
    the current state, since B drives the rates) cannot be constrained: such rows are dropped
    instead of making the QP infeasible whenever the current rates are high.
    """
    nx, nu = pred.sx.shape[1], pred.ux.shape[0] // n
    sg, sx = pred.sg, pred.sx
    rows = np.array([i * nx + j for i in range(n) for j in BOUNDED_IDX])
    sel = rows[np.any(sg[rows] != 0.0, axis=1)]
    is_angle = np.isin(sel % nx, ANGLE_IDX)
    bound = np.where(is_angle, lim.angle_max, lim.rate_max)
    cu = np.ascontiguousarray(pred.ug[0::nu, :])
    cux = np.ascontiguousarray(pred.ux[0::nu, :])
    return BoundedRows(cu, cux, sg[sel, :], sx[sel, :], sel, bound,
                       np.array([BOUNDED_IDX.index(i % nx) for i in sel]))


def closed_form_maps(pred: Prediction, cost: CondensedCost, rows: BoundedRows,
                     m_unc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cf_check, cf_plan, cf_cost): with G = M dX0 every quantity of a step is linear in dX0,
    so the maps are composed once and a closed-form step costs two small products.

    cf_check (4N + N + B, 12): [G; U1 - Ue1; bounded states]; cf_plan (4N + 12N, 12):
    [dU_{0..N-1}; dX_{1..N}]; cf_cost (12, 12): J(M dX0) = dX0' C dX0 (symmetrised).
    """
    cf_check = np.vstack([m_unc, rows.cu @ m_unc + rows.cux, _dot(rows.cs, m_unc) + rows.csx])
    cf_plan = np.vstack([pred.ux + _dot(pred.ug, m_unc), pred.sx + _dot(pred.sg, m_unc)])
    cf_cost = 0.5 * (m_unc.T @ _dot(cost.h, m_unc)) + cost.f.T @ m_unc + cost.w
    return cf_check, cf_plan, 0.5 * (cf_cost + cf_cost.T)


@dataclass(frozen=True)
class OffsetMaps:
    """How an affine term C = [c_0 .. c_{N-1}] (12N,) in the error dynamics
    e_{k+1} = Phi e_k + B g_k + c_k enters a step (reference and disturbance, docs/maths.md §11).

    sc (12N, 12N): e_{1..N} += sc C (block (i, j) = Phi^{i-j}, i >= j); uc (4N, 12N):
    v_{0..N-1} += uc C; fc (4N, 12N): linear term q += fc C; mc (4N, 12N): unconstrained
    optimum G* += mc C; cuc (N, 12N), csc (B, 12N): U1 and bounded-state rows; check_c, plan_c:
    the closed-form maps of C (as cf_check and cf_plan of dX0).
    """

    sc: np.ndarray
    uc: np.ndarray
    fc: np.ndarray
    mc: np.ndarray
    cuc: np.ndarray
    csc: np.ndarray
    check_c: np.ndarray
    plan_c: np.ndarray


def offset_maps(pred: Prediction, cost: CondensedCost, rows: BoundedRows, n: int) -> OffsetMaps:
    """The :class:`OffsetMaps` of one weight set, from the same powers of Phi (eqs. 8, 9, 11).

    Built only when a step has an affine term (a reference): paper-mode steps never need them.
    """
    nx = pred.sx.shape[1]
    nu = pred.ux.shape[0] // n
    sc = np.zeros((nx * n, nx * n))
    stacked = pred.phi_pow[:n].reshape(n * nx, nx)  # Phi^0 .. Phi^{N-1}
    for j in range(n):
        sc[j * nx:, j * nx:(j + 1) * nx] = stacked[:(n - j) * nx]
    uc = np.zeros((nu * n, nx * n))
    uc[nu:] = -(pred.k @ sc[:-nx].reshape(n - 1, nx, nx * n)).reshape((n - 1) * nu, nx * n)
    fc = 2.0 * (_dot(cost.qsg.T, sc) + _dot(cost.rug.T, uc))
    mc = -_cho_solve(cost.chol, fc)
    cuc = uc[0::nu, :]
    csc = sc[rows.sel, :]
    check_c = np.vstack([mc, rows.cu @ mc + cuc, _dot(rows.cs, mc) + csc])
    plan_c = np.vstack([uc + _dot(pred.ug, mc), sc + _dot(pred.sg, mc)])
    return OffsetMaps(sc, uc, fc, mc, cuc, csc, check_c, plan_c)


@dataclass(frozen=True)
class StepMaps:
    """Per-step data of the paper's step, stacked and bounded once per weight set (so a
    closed-form step is one product and one comparison).

    cf_step (4 + N + B, 12): [dU_0; U1 - Ue1 at k = 0..N-1; bounded states] at G = M dX0 (the
    rows of cf_plan and cf_check, so the same products to the bit); cf_add (N + B,): Ue1 on the
    U1 rows, 0 on the others; cf_lo, cf_hi (N + B,): [U1 limits; -bound, bound], so the closed
    form is feasible iff cf_lo <= cf_step[4:] dX0 + cf_add <= cf_hi (eq. 12).
    qp_lo, qp_hi (N + B,): the constant parts of the hard QP bounds [u1 limits - m g; -+bound];
    bound_tol (B,): bound + the hard answer's tolerance; ux0 (4, 12), ug0 (4, 4N): the dU_0
    rows of ux, ug; hard_finite: whether the constant parts of the hard bounds are finite
    (then the back-end's inf mapping is skipped); reach: the closed form's sufficient
    feasibility test (:class:`ReachTest`).
    """

    cf_step: np.ndarray
    cf_add: np.ndarray
    cf_lo: np.ndarray
    cf_hi: np.ndarray
    qp_lo: np.ndarray
    qp_hi: np.ndarray
    bound_tol: np.ndarray
    ux0: np.ndarray
    ug0: np.ndarray
    hard_finite: bool = True
    reach: ReachTest | None = None


#: Tolerance (rad, rad/s) on the state bounds of a hard-QP answer (the solvers' own tolerance).
HARD_TOL = 1e-3


def step_maps(pred: Prediction, rows: BoundedRows, cf_check: np.ndarray, cf_plan: np.ndarray,
              lim: Limits, hover_thrust: float, n: int) -> StepMaps:
    """The :class:`StepMaps` of one weight set for limits ``lim``, hover thrust m g (N) and
    horizon n; cf_check, cf_plan: those of :func:`closed_form_maps`."""
    ng, nb = 4 * n, len(rows.bound)
    cf_step = np.ascontiguousarray(np.vstack([cf_plan[:4], cf_check[ng:]]))
    cf_add = np.concatenate([np.full(n, hover_thrust), np.zeros(nb)])
    cf_lo = np.concatenate([np.full(n, lim.u1_min), -rows.bound])
    cf_hi = np.concatenate([np.full(n, lim.u1_max), rows.bound])
    qp_lo = np.concatenate([np.full(n, lim.u1_min - hover_thrust), -rows.bound])
    qp_hi = np.concatenate([np.full(n, lim.u1_max - hover_thrust), rows.bound])
    return StepMaps(cf_step, cf_add, cf_lo, cf_hi, qp_lo, qp_hi, rows.bound + HARD_TOL,
                    np.ascontiguousarray(pred.ux[:4]), np.ascontiguousarray(pred.ug[:4]),
                    bool(np.isfinite(qp_lo).all() and np.isfinite(qp_hi).all()),
                    reach_test(cf_step, rows, lim, hover_thrust, n))


#: Relative slack of :meth:`ReachTest.holds` (far above the rounding of the products it bounds).
REACH_SLACK = 1e-9


@dataclass(frozen=True, eq=False)
class ReachTest:
    """A sufficient test of eq. 12 for the closed form toward a steady-state target, on 7
    numbers instead of the N + B rows (the usual high-rate step near the target passes it; when
    it fails the rows are checked one by one, so no feasible closed form is lost that way).

    Row r of the closed form's bounded rows is w_r = cf_step[4 + r] e0 (e0 (12,) the error), so
    |w_r| <= sum_j |cf_step[4 + r, j]| |e0_j| <= reach[group(r)] |e0|, with groups 0: the U1
    rows, 1 + i: the rows of quantity BOUNDED_IDX[i]. A steady-state target (dU1_s, phi_s,
    theta_s) shifts the U1 rows to Ue1 + dU1_s + w, the phi and theta rows by phi_s, theta_s
    (the others by 0), so every bound holds when each group's reach is within its margin.

    reach (7, 12); u1 (lo, hi) N: the U1 limits less Ue1; bound (6,): the smallest bound of each
    quantity's rows (rad, rad/s; inf when it has none); u0 (4, 12): the rows of dU_0 (v_0 at G
    = M e0), contiguous.
    """

    reach: np.ndarray
    u1: tuple[float, float]
    bound: tuple[float, ...]
    u0: np.ndarray

    def holds(self, e0: np.ndarray, du1: float, phi: float, theta: float) -> bool:
        """True when every bound of eq. 12 surely holds for the closed form with error e0 (12,)
        toward the steady state (dU1_s N, phi_s rad, theta_s rad); False: check the rows."""
        r = (self.reach @ np.abs(e0)).tolist()  # [U1, phi, theta, psi, p, q, r] reaches
        (lo, hi), b, k = self.u1, self.bound, 1.0 - REACH_SLACK
        return (r[0] <= min(hi - du1, du1 - lo) * k and r[1] <= (b[0] - abs(phi)) * k
                and r[2] <= (b[1] - abs(theta)) * k and r[3] <= b[2] * k and r[4] <= b[3] * k
                and r[5] <= b[4] * k and r[6] <= b[5] * k)


def reach_test(cf_step: np.ndarray, rows: BoundedRows, lim: Limits, hover_thrust: float,
               n: int) -> ReachTest:
    """The :class:`ReachTest` of a closed form cf_step (4 + N + B, 12) with bounded rows
    ``rows``, limits ``lim``, hover thrust (N) and horizon n."""
    mag = np.abs(cf_step[4:])
    reach = np.zeros((1 + len(BOUNDED_IDX), cf_step.shape[1]))
    reach[0] = mag[:n].max(axis=0)
    bound = []
    for i in range(len(BOUNDED_IDX)):
        mine = rows.quantity == i
        if mine.any():
            reach[1 + i] = mag[n:][mine].max(axis=0)
        bound.append(float(rows.bound[mine].min()) if mine.any() else math.inf)
    return ReachTest(reach, (lim.u1_min - hover_thrust, lim.u1_max - hover_thrust), tuple(bound),
                     np.ascontiguousarray(cf_step[:4]))
