"""QP solver back-ends for the MPC: minimise 1/2 z'Hz + q'z subject to lo <= A z <= hi.

Each back-end is set up once with H and A (which depend only on the weights) and then solved
repeatedly with new q, lo, hi and an optional warm start, as the MPC needs every step.

- ``daqp`` (default): DAQP, a dual active-set solver for small dense QPs; exact active set,
  warm-started from the previous one. On this problem it is about 26x faster than OSQP per QP
  step with the same answers (``make bench``, bench/RESULTS.md).
- ``osqp``: OSQP, operator splitting, with solution polishing for an exact active set (SPEC 5's
  default; stops at its 1e-4 tolerance when polishing fails).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

BACKENDS = ("osqp", "daqp")


@dataclass(frozen=True)
class QpSettings:
    """Solver settings shared by the back-ends.

    eps_abs, eps_rel: OSQP tolerances (polishing then refines to the exact active set);
    max_iter: iteration limit; polish: OSQP polishing; time_limit: s, 0 = none.
    """

    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 4000
    polish: bool = True
    time_limit: float = 0.0


@dataclass(frozen=True)
class QpResult:
    """x: (n,) solution or None; ok: usable optimum; infeasible: solver proved infeasibility;
    status: solver's text; iterations: solver iterations."""

    x: np.ndarray | None
    ok: bool
    infeasible: bool
    status: str
    iterations: int


class OsqpBackend:
    """OSQP set up once; per solve, only q, lo, hi (and the warm start) change."""

    def __init__(self, h: np.ndarray, a: np.ndarray, settings: QpSettings = QpSettings()) -> None:
        import osqp

        self._osqp = osqp
        n, m = h.shape[0], a.shape[0]
        kw = dict(
            verbose=False, eps_abs=settings.eps_abs, eps_rel=settings.eps_rel,
            max_iter=settings.max_iter, polishing=settings.polish, warm_starting=True,
        )
        if settings.time_limit > 0:
            kw["time_limit"] = settings.time_limit
        self._solver = osqp.OSQP()
        self._solver.setup(
            sparse.triu(sparse.csc_matrix(h), format="csc"), np.zeros(n),
            sparse.csc_matrix(a), np.full(m, -np.inf), np.full(m, np.inf), **kw,
        )
        s = osqp.SolverStatus
        self._solved = {s.OSQP_SOLVED, s.OSQP_SOLVED_INACCURATE}
        self._infeasible = {s.OSQP_PRIMAL_INFEASIBLE, s.OSQP_PRIMAL_INFEASIBLE_INACCURATE}

    def solve(
        self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, x0: np.ndarray | None = None
    ) -> QpResult:
        """Solve with linear term q (n,), bounds lo, hi (m,), optional primal warm start (n,)."""
        self._solver.update(q=q, l=lo, u=hi)
        if x0 is not None:
            self._solver.warm_start(x=x0)
        res = self._solver.solve(raise_error=False)
        ok = res.info.status_val in self._solved and res.x is not None and bool(
            np.all(np.isfinite(res.x))
        )
        return QpResult(
            x=np.array(res.x, dtype=float) if ok else None,
            ok=ok,
            infeasible=res.info.status_val in self._infeasible,
            status=str(res.info.status),
            iterations=int(res.info.iter),
        )


class DaqpBackend:
    """DAQP workspace set up once (factorisation of H reused); warm-started by its active set."""

    def __init__(self, h: np.ndarray, a: np.ndarray, settings: QpSettings = QpSettings()) -> None:
        try:
            import daqp
        except ImportError as exc:  # pinned in requirements.txt; a ROS install may lack it
            raise ValueError("solver 'daqp' needs the daqp package (pip install daqp)") from exc
        self._model = daqp.Model()
        n, m = h.shape[0], a.shape[0]
        # set up (factorise H, allocate) now, with every bound inactive; solves only update
        self._model.setup(
            np.ascontiguousarray(h, dtype=float), np.zeros(n), np.ascontiguousarray(a, dtype=float),
            np.full(m, 1e30), np.full(m, -1e30),
        )
        settings_ = {"iter_limit": int(settings.max_iter)}
        if settings.time_limit > 0:
            settings_["time_limit"] = float(settings.time_limit)
        self._model.settings = settings_

    @staticmethod
    def _finite(b: np.ndarray, sign: float) -> np.ndarray:
        return np.where(np.isfinite(b), b, sign * 1e30)

    def solve(
        self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, x0: np.ndarray | None = None
    ) -> QpResult:
        """Solve with linear term q (n,), bounds lo, hi (m,); DAQP warm-starts from its last
        active set, so ``x0`` is not needed."""
        lo, hi = self._finite(lo, -1.0), self._finite(hi, 1.0)
        self._model.update(f=np.asarray(q, dtype=float), bupper=hi, blower=lo)
        x, _fval, flag, info = self._model.solve()
        ok = flag in (1, 2) and x is not None and bool(np.all(np.isfinite(x)))
        return QpResult(
            x=np.array(x, dtype=float) if ok else None,
            ok=ok,
            infeasible=flag == -1,
            status={1: "solved", 2: "solved (soft)", -1: "primal infeasible"}.get(
                flag, f"daqp exitflag {flag}"
            ),
            iterations=int(info.get("iterations", 0)),
        )


def make_backend(name: str, h: np.ndarray, a: np.ndarray, settings: QpSettings = QpSettings()):
    """Back-end ``name`` (one of BACKENDS) for Hessian h (n, n) and constraint matrix a (m, n)."""
    if name == "osqp":
        return OsqpBackend(h, a, settings)
    if name == "daqp":
        return DaqpBackend(h, a, settings)
    raise ValueError(f"solver must be one of {BACKENDS}, got {name!r}")
