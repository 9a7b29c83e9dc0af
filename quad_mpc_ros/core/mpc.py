"""Dual-mode MPC: perturbations on a stabilising LQR law, condensed QP (paper eqs. 8-12, SPEC 5).

Coordinates are errors to the target: dX = X - X_target (position, wrapped yaw), dU = U - Ue,
Ue = [m g, 0, 0, 0]. The law dU_k = -Kcl dX_k + g_k (eq. 10) is expanded over the horizon N
(eqs. 9, 11) so the cost (eq. 8) is a quadratic in G = [g_0 ... g_{N-1}] (4N unknowns)::

    J(G) = 1/2 G' H G + (F dX0)' G + dX0' W dX0

H depends only on the weights (and the model), so the QP is set up once per weight set and each
step only updates its linear term and bounds (warm-started from the shifted previous plan).

Constraints (eq. 12): U1 in [u1_min, u1_max] on every predicted input (hard); |phi|, |theta|,
|yaw error| <= angle_max and |rates| <= rate_max on every predicted state (soft: SPEC 5 choice).
Soft constraints use one non-negative slack per bounded quantity (6 slacks, each bounding that
quantity's worst violation over the horizon) with an exact L1 penalty plus a small quadratic term.

Fast path: the cost is strictly convex, so when the unconstrained optimum -H^-1 F dX0 satisfies
every bound it *is* the QP optimum (with zero slack). This is checked exactly and, when true, no
iterative solve is needed (the usual case once the vehicle approaches the target).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .linearize import METHODS, hover_model
from .lqr import DARE_EPSILON, stabilizing_gain
from .params import QuadParams
from .qp import BACKENDS, QpSettings, make_backend
from .weights import PAPER_LEARNED, validate_weights

#: Indices of the bounded state entries in dX: phi, theta, psi (angles), and their rates.
ANGLE_IDX = (3, 4, 5)
RATE_IDX = (9, 10, 11)
BOUNDED_IDX = ANGLE_IDX + RATE_IDX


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
class MpcOptions:
    """Solver and formulation options.

    discretization: "euler" (paper eq. 7) or "zoh".
    solver: QP back-end, "daqp" (default: see bench/RESULTS.md) or "osqp" (``core.qp``).
    qp: back-end settings.
    soft_penalty_linear / soft_penalty_quadratic: exact-penalty weights on state-bound slacks.
    dare_epsilon: regularisation of R_i in the DARE only (SPEC 5).
    fast_path: use the closed-form optimum when no bound is active (exact, see module doc).
    """

    discretization: str = "euler"
    solver: str = "daqp"
    qp: QpSettings = QpSettings()
    soft_penalty_linear: float = 1e5
    soft_penalty_quadratic: float = 1e2
    dare_epsilon: float = DARE_EPSILON
    fast_path: bool = True

    def __post_init__(self) -> None:
        if self.solver not in BACKENDS:
            raise ValueError(f"solver must be one of {BACKENDS}, got {self.solver!r}")
        if self.discretization not in METHODS:
            raise ValueError(f"discretization must be one of {METHODS}, got {self.discretization!r}")
        if not (self.soft_penalty_linear > 0 and self.soft_penalty_quadratic >= 0):
            raise ValueError("soft penalties must be positive (linear) and >= 0 (quadratic)")


@dataclass(frozen=True)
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
    """

    u: np.ndarray
    g: np.ndarray
    predicted_states: np.ndarray
    predicted_inputs: np.ndarray
    status: str
    method: str
    iterations: int
    solve_time: float
    stage_cost: float
    cost: float

    @property
    def fallback(self) -> bool:
        """True when the stabilising law was applied because the QP had no usable solution."""
        return self.method == "fallback"


@dataclass
class _Problem:
    """Matrices of the condensed QP for one weight set and one hover heading."""

    k: np.ndarray  # (4, 12) LQR gain Kcl
    p: np.ndarray  # (12, 12) terminal weight
    sx: np.ndarray  # (12N, 12) dX_{1..N} from dX0
    sg: np.ndarray  # (12N, 4N) dX_{1..N} from G
    ux: np.ndarray  # (4N, 12) dU_{0..N-1} from dX0
    ug: np.ndarray  # (4N, 4N) dU_{0..N-1} from G
    h: np.ndarray  # (4N, 4N) Hessian
    f: np.ndarray  # (4N, 12) linear term map, q = F dX0
    w: np.ndarray  # (12, 12) constant term map
    m_unc: np.ndarray  # (4N, 12) unconstrained optimum map, G* = M dX0
    cu: np.ndarray  # (N, 4N) U1 rows of ug
    cux: np.ndarray  # (N, 12) U1 rows of ux
    cs: np.ndarray  # (6N, 4N) bounded-state rows of sg
    csx: np.ndarray  # (6N, 12) bounded-state rows of sx
    bound: np.ndarray  # (6N,) state bounds
    quantity: np.ndarray  # (6N,) index into BOUNDED_IDX of each bounded-state row
    cf_check: np.ndarray  # (4N + N + 6N, 12) [M; U1 rows; bounded-state rows] at G = M dX0
    cf_plan: np.ndarray  # (4N + 12N, 12) [dU_{0..N-1}; dX_{1..N}] at G = M dX0
    cf_cost: np.ndarray  # (12, 12) plan cost J at G = M dX0: J = dX0' C dX0
    hard: object | None = None  # QP back-end, hard state bounds (set up lazily)
    soft: object | None = None  # QP back-end with slacks (set up lazily, rarely needed)


class MPC:
    """Dual-mode MPC guidance for the quadcopter (paper Section 3).

    params: vehicle model; q: (12,) Q_i diagonal; r: (4,) R_i diagonal; horizon: N (steps);
    dt: T (s); options: :class:`MpcOptions`. Defaults: QBall 2, paper-learned weights, N=30, T=0.1.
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
            raise ValueError(f"horizon must be a positive integer, got {horizon!r}")
        self.dt = float(params.dt if dt is None else dt)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        self.options = options
        self.ue = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
        self.q, self.r = validate_weights(q, r)
        self._yaw = 0.0
        self._prob = self._build(self.q, self.r, self._yaw)
        self._prev_g: np.ndarray | None = None

    # ------------------------------------------------------------------ set-up
    def set_weights(self, q: np.ndarray, r: np.ndarray) -> None:
        """Replace Q_i, R_i diagonals; rebuilds gain, terminal weight and QP (once per set)."""
        q, r = validate_weights(q, r)
        self._prob = self._build(q, r, self._yaw)
        self.q, self.r = q, r
        self._prev_g = None

    def check_weights(self, q: np.ndarray, r: np.ndarray, yaw: float | None = None) -> None:
        """Raise ValueError with the reason when (q, r) cannot make this MPC: invalid values,
        no stabilising LQR law, or a singular QP Hessian. Changes nothing (costs one build).

        yaw: hover heading to check at (rad), default the current one.
        """
        q, r = validate_weights(q, r)
        self._build(q, r, self._yaw if yaw is None else float(yaw))

    def prepare(self) -> None:
        """Set the hard-bound QP back-end up now instead of at the first constrained step.

        For real-time loops: the set-up (factorisation, allocation; a few ms) then happens when
        the weights change, not inside a control step. Answers are unchanged.
        """
        prob = self._prob
        if prob.hard is None:
            prob.hard = make_backend(
                self.options.solver, prob.h, np.vstack([prob.cu, prob.cs]), self.options.qp
            )

    def reset(self) -> None:
        """Forget the previous plan and the QP back-ends' state (warm start, active set).

        The next solve behaves exactly as the first solve of a new MPC with the same weights,
        without rebuilding the condensed matrices (use at the start of a new episode).
        """
        self._prev_g = None
        self._prob.hard = None
        self._prob.soft = None

    @property
    def gain(self) -> np.ndarray:
        """(4, 12) stabilising gain Kcl of the current weight set."""
        return self._prob.k

    @property
    def terminal_weight(self) -> np.ndarray:
        """(12, 12) terminal weight P (DARE solution) of the current weight set."""
        return self._prob.p

    def _build(self, q: np.ndarray, r: np.ndarray, yaw: float) -> _Problem:
        """Condensed QP matrices for weights (q, r) linearised at heading ``yaw`` (rad)."""
        n, nx, nu = self.horizon, 12, 4
        a, b = hover_model(self.params, self.dt, self.options.discretization, yaw)
        k, p = stabilizing_gain(a, b, q, r, self.options.dare_epsilon)
        phi = a - b @ k  # closed-loop matrix
        # eq. 9 / 11 expanded: dX_k = Phi^k dX0 + sum_{j<k} Phi^{k-1-j} B g_j. Every block of
        # the prediction matrices is one of N small products, so they are filled blockwise
        # (block Toeplitz, lower triangular) rather than by dense products of the stacked maps.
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
        # eq. 8 incl. terminal: Qbar = blockdiag(Q, ..., Q, Q + P), Rbar = blockdiag(R, ..., R),
        # applied as row scalings (plus P on the last block) instead of dense 12N x 12N products.
        q_rows, r_rows = np.tile(q, n)[:, None], np.tile(r, n)[:, None]
        qsg, qsx = q_rows * sg, q_rows * sx  # Qbar Sg, Qbar Sx
        qsg[-nx:] += p @ sg[-nx:]
        qsx[-nx:] += p @ sx[-nx:]
        rug, rux = r_rows * ug, r_rows * ux  # Rbar Ug, Rbar Ux
        h = 2.0 * (_dot(sg.T, qsg) + _dot(ug.T, rug))
        h = 0.5 * (h + h.T)
        f = 2.0 * (_dot(sg.T, qsx) + _dot(ug.T, rux))
        w = sx.T @ qsx + ux.T @ rux
        # G* = -H^-1 F dX0 by Cholesky, H = L L', and two triangular solves (measured faster
        # than scipy's cho_solve / potrs with a threaded OpenBLAS on a busy machine)
        try:
            chol = np.linalg.cholesky(h)
        except np.linalg.LinAlgError:
            raise ValueError(
                "weights make the QP Hessian singular (not positive definite): some input "
                "direction costs nothing over the horizon; raise the zero weights"
            ) from None
        m_unc = -scipy.linalg.solve_triangular(
            chol.T, scipy.linalg.solve_triangular(chol, f, lower=True), lower=False
        )
        lim = self.params.limits
        rows = np.array([i * nx + j for i in range(n) for j in BOUNDED_IDX])
        # A predicted quantity the perturbations cannot influence (the angles at k = 1 depend
        # only on the current state, since B drives the rates) cannot be constrained: such rows
        # are dropped instead of making the QP infeasible whenever the current rates are high.
        sel = rows[np.any(sg[rows] != 0.0, axis=1)]
        is_angle = np.isin(sel % nx, ANGLE_IDX)
        bound = np.where(is_angle, lim.angle_max, lim.rate_max)
        cu = np.ascontiguousarray(ug[0::nu, :])
        cux = np.ascontiguousarray(ux[0::nu, :])
        cs, csx = sg[sel, :], sx[sel, :]
        # Closed form (fast path): with G = M dX0 every quantity of the step is linear in dX0,
        # so the maps are composed once here and a step costs two small products.
        cf_check = np.vstack([m_unc, cu @ m_unc + cux, _dot(cs, m_unc) + csx])
        cf_plan = np.vstack([ux + _dot(ug, m_unc), sx + _dot(sg, m_unc)])
        cf_cost = 0.5 * (m_unc.T @ _dot(h, m_unc)) + f.T @ m_unc + w  # J(M dX0) = dX0' C dX0
        prob = _Problem(
            k=k, p=p, sx=sx, sg=sg, ux=ux, ug=ug, h=h, f=f, w=w, m_unc=m_unc,
            cu=cu, cux=cux, cs=cs, csx=csx, bound=bound,
            quantity=np.array([BOUNDED_IDX.index(i % nx) for i in sel]),
            cf_check=cf_check, cf_plan=cf_plan, cf_cost=0.5 * (cf_cost + cf_cost.T),
        )
        return prob  # QP back-ends are set up lazily: most steps need only the closed form

    def _soft_matrices(self, prob: _Problem) -> tuple[np.ndarray, np.ndarray]:
        """(H, A) of the soft QP over z = [G (4N), s (6)]: one slack per bounded quantity."""
        n, ng, ns = self.horizon, 4 * self.horizon, len(BOUNDED_IDX)
        h = scipy.linalg.block_diag(prob.h, 2.0 * self.options.soft_penalty_quadratic * np.eye(ns))
        slack_map = np.eye(ns)[prob.quantity]  # row (k, i) -> slack i
        a = np.vstack(
            [
                np.hstack([prob.cu, np.zeros((n, ns))]),
                np.hstack([prob.cs, -slack_map]),  # upper bounds: cs G - s <= b - offset
                np.hstack([prob.cs, slack_map]),  # lower bounds: cs G + s >= -b - offset
                np.hstack([np.zeros((ns, ng)), np.eye(ns)]),  # s >= 0
            ]
        )
        return h, a

    def _bounds(self, prob: _Problem, dx0: np.ndarray, soft: bool) -> tuple[np.ndarray, np.ndarray]:
        """Constraint bounds (lo, hi) of the hard or soft QP rows for initial error dX0 (12,)."""
        lim = self.params.limits
        mg = self.ue[0]
        u1_off = prob.cux @ dx0
        s_off = prob.csx @ dx0
        u_lo, u_hi = lim.u1_min - mg - u1_off, lim.u1_max - mg - u1_off
        if not soft:
            return (
                np.concatenate([u_lo, -prob.bound - s_off]),
                np.concatenate([u_hi, prob.bound - s_off]),
            )
        ns = len(BOUNDED_IDX)
        inf = np.full(s_off.shape, np.inf)
        lo = np.concatenate([u_lo, -inf, -prob.bound - s_off, np.zeros(ns)])
        hi = np.concatenate([u_hi, prob.bound - s_off, inf, np.full(ns, np.inf)])
        return lo, hi

    # ------------------------------------------------------------------ per step
    def error_state(self, x: np.ndarray, target: np.ndarray) -> np.ndarray:
        """dX (12,) = X - X_target with the yaw error wrapped to [-pi, pi)."""
        dx = x.copy()
        dx[0:3] -= target[0:3]
        dx[5] = (x[5] - target[3] + math.pi) % (2.0 * math.pi) - math.pi
        return dx

    def _check_inputs(self, x: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        if x.shape != (12,):
            raise ValueError(f"x must have shape (12,), got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError(f"x must be finite, got {x.tolist()}")
        target = np.asarray(target, dtype=float)
        if target.shape == (3,):
            target = np.append(target, 0.0)
        if target.shape != (4,):
            raise ValueError(f"target must have shape (3,) or (4,), got {target.shape}")
        if not np.isfinite(target).all():
            raise ValueError(f"target must be finite, got {target.tolist()}")
        return x, target

    def solve(self, x: np.ndarray, target: np.ndarray = np.zeros(3)) -> MpcSolution:
        """One receding-horizon step: plan from state ``x`` toward ``target``.

        x: (12,) current state, SI units; target: (3,) position (m) or (4,) position + yaw (rad).
        Returns the applied input U_0 = Ue - Kcl dX0 + g_0* and the plan (see MpcSolution).
        Raises ValueError on bad shapes or non-finite values.
        """
        t0 = time.perf_counter()
        x, target = self._check_inputs(x, target)
        if target[3] != self._yaw:
            self._yaw = float(target[3])
            self._prob = self._build(self.q, self.r, self._yaw)
            self._prev_g = None
        prob = self._prob
        dx0 = self.error_state(x, target)
        if self.options.fast_path:
            closed = prob.cf_check @ dx0  # [G_unc; U1 - Ue1; bounded states] at G = M dX0
            if self._closed_form_feasible(prob, closed):
                ng = 4 * self.horizon
                plan = prob.cf_plan @ dx0  # [dU; dX_1..N] (eqs. 9-11)
                cost = float(dx0 @ prob.cf_cost @ dx0)
                return self._make_solution(
                    dx0, target, closed[:ng], "closed_form", "closed_form", 0, t0,
                    plan=plan, cost=cost,
                )
        g, status, iters = self._solve_qp(prob, dx0)
        if g is None or not np.all(np.isfinite(g)):
            return self._fallback(dx0, target, status, iters, t0)
        return self._make_solution(dx0, target, g, status, "qp", iters, t0)

    def _closed_form_feasible(self, prob: _Problem, closed: np.ndarray) -> bool:
        """Whether the unconstrained optimum meets every bound, from ``closed`` = cf_check dX0
        (the same test as :meth:`_feasible`, on the precomposed maps)."""
        ng, n = 4 * self.horizon, self.horizon
        lim = self.params.limits
        u1 = self.ue[0] + closed[ng:ng + n]
        if u1.min() < lim.u1_min or u1.max() > lim.u1_max:
            return False
        return bool((np.abs(closed[ng + n:]) <= prob.bound).all())

    def _feasible(self, prob: _Problem, dx0: np.ndarray, g: np.ndarray) -> bool:
        """True when perturbations G (4N,) satisfy every input and state bound exactly."""
        lim = self.params.limits
        u1 = self.ue[0] + prob.cu @ g + prob.cux @ dx0
        if u1.min() < lim.u1_min or u1.max() > lim.u1_max:
            return False
        return bool(np.all(np.abs(prob.cs @ g + prob.csx @ dx0) <= prob.bound))

    def _within(self, prob: _Problem, dx0: np.ndarray, g: np.ndarray, tol: float = 1e-3) -> bool:
        """Whether a back-end's hard-QP answer G really meets the state bounds (to ``tol``, in
        rad or rad/s: the solvers' own tolerance, far below anything that matters in flight)."""
        return bool(np.all(np.abs(prob.cs @ g + prob.csx @ dx0) <= prob.bound + tol))

    def _solve_qp(self, prob: _Problem, dx0: np.ndarray) -> tuple[np.ndarray | None, str, int]:
        """Constrained solve for dX0; returns (G or None, status text, iterations).

        Two phases, one problem: the QP with hard state bounds is tried first; only when it is
        infeasible is the slack (soft) QP solved. With an exact penalty both have the same
        optimum whenever the hard QP is feasible, and the hard QP is far easier for OSQP.
        """
        o = self.options
        ng, ns = 4 * self.horizon, len(BOUNDED_IDX)
        qg = prob.f @ dx0
        warm = None
        if self._prev_g is not None:  # shifted previous plan; the law takes over at the end
            warm = np.concatenate([self._prev_g[4:], np.zeros(4)])
        self.prepare()
        lo, hi = self._bounds(prob, dx0, soft=False)
        res = prob.hard.solve(qg, lo, hi, warm)
        iters = res.iterations
        if res.ok and self._within(prob, dx0, res.x):
            return res.x, res.status, iters
        if prob.soft is None:
            prob.soft = make_backend(o.solver, *self._soft_matrices(prob), o.qp)
        lo, hi = self._bounds(prob, dx0, soft=True)
        q_soft = np.concatenate([qg, np.full(ns, o.soft_penalty_linear)])
        x0 = None if warm is None else np.concatenate([warm, np.zeros(ns)])
        res2 = prob.soft.solve(q_soft, lo, hi, x0)
        iters += res2.iterations
        status = f"soft: {res2.status} (hard: {res.status})"
        if not res2.ok:
            return None, status, iters
        return res2.x[:ng], status, iters

    def _make_solution(
        self, dx0: np.ndarray, target: np.ndarray, g: np.ndarray, status: str, method: str,
        iters: int, t0: float, plan: np.ndarray | None = None, cost: float | None = None,
    ) -> MpcSolution:
        """Solution for perturbations g (4N,); ``plan`` ((4N + 12N,) [dU; dX_1..N]) and ``cost``
        may be given when already known (closed form), else they are computed from g."""
        prob = self._prob
        lim = self.params.limits
        n4 = 4 * self.horizon
        du = prob.ux @ dx0 + prob.ug @ g if plan is None else plan[:n4]
        u = self.ue + du[:4]
        u[0] = min(max(u[0], lim.u1_min), lim.u1_max)  # solver tolerance only; bound is hard
        if not np.isfinite(u).all():
            return self._fallback(dx0, target, "non-finite input", iters, t0)
        self._prev_g = g
        if plan is None:
            dx_pred = (prob.sx @ dx0 + prob.sg @ g).reshape(self.horizon, 12)
            cost = float(0.5 * g @ prob.h @ g + (prob.f @ dx0) @ g + dx0 @ prob.w @ dx0)
        else:
            dx_pred = plan[n4:].reshape(self.horizon, 12)
        return MpcSolution(
            u=u,
            g=g.reshape(self.horizon, 4).copy(),
            predicted_states=self._absolute(dx_pred, target),
            predicted_inputs=self.ue + du.reshape(self.horizon, 4),
            status=status,
            method=method,
            iterations=iters,
            solve_time=time.perf_counter() - t0,
            stage_cost=self._stage_cost(dx0, u),
            cost=cost,
        )

    def _absolute(self, dx: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Error states (..., 12) -> absolute states (position and yaw offset by the target)."""
        out = dx.copy()
        out[..., 0:3] += target[0:3]
        out[..., 5] += target[3]
        return out

    def _stage_cost(self, dx0: np.ndarray, u: np.ndarray) -> float:
        du = u - self.ue
        return float(dx0 @ (self.q * dx0) + du @ (self.r * du))

    def _fallback(
        self, dx0: np.ndarray, target: np.ndarray, reason: str, iters: int, t0: float
    ) -> MpcSolution:
        """Stabilising law with U1 clipped to its bounds (SPEC 5 failure mode)."""
        lim = self.params.limits
        k = self._prob.k
        u = self.ue - k @ dx0
        u[0] = min(max(u[0], lim.u1_min), lim.u1_max)
        if not np.all(np.isfinite(u)):  # cannot happen for finite dX0; keep the guarantee anyway
            u = self.ue.copy()
        self._prev_g = None
        # prediction under the pure law (g = 0)
        dx_pred = (self._prob.sx @ dx0).reshape(self.horizon, 12)
        du = (self._prob.ux @ dx0).reshape(self.horizon, 4)
        return MpcSolution(
            u=u,
            g=np.zeros((self.horizon, 4)),
            predicted_states=self._absolute(dx_pred, target),
            predicted_inputs=self.ue + du,
            status=f"fallback: {reason}",
            method="fallback",
            iterations=iters,
            solve_time=time.perf_counter() - t0,
            stage_cost=self._stage_cost(dx0, u),
            cost=float(dx0 @ self._prob.w @ dx0),
        )
