# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Dual-mode MPC: closed form vs an independent dynamic-programming solution, bounds, fallback."""
import numpy as np
import pytest

from quad_mpc_ros.core.control.estimator import disturbance_matrix
from quad_mpc_ros.core.control.mpc import MPC, MpcOptions
from quad_mpc_ros.core.control.qp import QpSettings
from quad_mpc_ros.core.control.reference import Reference
from quad_mpc_ros.core.control.steady_state import FeedForward, reference_states
from quad_mpc_ros.core.control.weights import PAPER_LEARNED, TRIAL_AND_ERROR
from quad_mpc_ros.core.experiments.episode import hover_state
from quad_mpc_ros.core.model.linearize import hover_model

# Aggressive weights: big position weights, cheap angles -> bounds become active from the start.
AGGRESSIVE_Q = np.array([512, 512, 512, 1, 1, 1, 1, 1, 1, 1, 1, 1], dtype=float)
AGGRESSIVE_R = np.array([1, 1, 1, 1], dtype=float)


def dp_perturbations(mpc: MPC, dx0: np.ndarray) -> np.ndarray:
    """Optimal unconstrained G (N, 4) by backward Riccati recursion over the horizon.

    Independent of the condensed QP: eq. 8 is a finite-horizon LQ problem with stage weights
    Q (k = 1..N), R (k = 0..N-1) and terminal Q + P; its optimal input is u_k = -K_k x_k, so the
    perturbation on the law is g_k = (Kcl - K_k) x_k.
    """
    a, b = hover_model(mpc.params, mpc.dt, mpc.options.discretization)
    q, r = np.diag(mpc.q), np.diag(mpc.r)
    n = mpc.horizon
    pk = q + mpc.terminal_weight
    gains = []
    for k in range(n - 1, -1, -1):
        kk = np.linalg.solve(r + b.T @ pk @ b, b.T @ pk @ a)
        gains.append(kk)
        pk = (q if k > 0 else 0 * q) + a.T @ pk @ (a - b @ kk)
    gains.reverse()
    x = dx0.copy()
    g = np.zeros((n, 4))
    for k in range(n):
        g[k] = (mpc.gain - gains[k]) @ x
        x = (a - b @ gains[k]) @ x
    return g


@pytest.fixture(params=[PAPER_LEARNED, TRIAL_AND_ERROR], ids=lambda w: w.name)
def weights(request):
    return request.param


def small_offset_state() -> np.ndarray:
    x = hover_state((0.3, -0.2, 0.25))
    x[6] = 0.05
    return x


def test_closed_form_equals_dynamic_programming(weights):
    mpc = MPC(q=weights.q, r=weights.r)
    sol = mpc.solve(small_offset_state(), np.zeros(3))
    assert sol.method == "closed_form"
    np.testing.assert_allclose(sol.g, dp_perturbations(mpc, small_offset_state()), atol=1e-8)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_qp_equals_closed_form_when_no_bound_active(weights, solver):
    fast = MPC(q=weights.q, r=weights.r).solve(small_offset_state())
    slow = MPC(q=weights.q, r=weights.r, options=MpcOptions(solver=solver, fast_path=False))
    sol = slow.solve(small_offset_state())
    assert sol.method == "qp"
    np.testing.assert_allclose(sol.g, fast.g, atol=1e-6)
    np.testing.assert_allclose(sol.u, fast.u, atol=1e-6)


def test_applied_input_is_law_plus_first_perturbation(paper_start):
    mpc = MPC()
    sol = mpc.solve(paper_start)
    expected = mpc.ue - mpc.gain @ paper_start + sol.g[0]  # target at the origin
    np.testing.assert_allclose(sol.u, expected, atol=1e-12)
    np.testing.assert_allclose(sol.predicted_inputs[0], sol.u, atol=1e-12)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_bounds_hold_on_predictions(paper_start, solver, params):
    mpc = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R, options=MpcOptions(solver=solver))
    prob = mpc.formulation.problem
    unconstrained = prob.m_unc @ paper_start  # what the plan would be without bounds
    assert np.abs(prob.cs @ unconstrained + prob.csx @ paper_start).max() > 0.35
    sol = mpc.solve(paper_start)
    assert sol.method == "qp" and not sol.status.startswith("soft")
    lim = params.limits
    assert sol.predicted_inputs[:, 0].min() >= lim.u1_min - 1e-6
    assert sol.predicted_inputs[:, 0].max() <= lim.u1_max + 1e-6
    # angles from k = 2 (k = 1 is fixed by the current state) and all rates
    assert np.abs(sol.predicted_states[1:, 3:6]).max() <= lim.angle_max + 1e-3
    assert np.abs(sol.predicted_states[:, 9:12]).max() <= lim.rate_max + 1e-3


def test_backends_agree_on_constrained_steps(paper_start):
    a = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R, options=MpcOptions(solver="osqp"))
    b = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R, options=MpcOptions(solver="daqp"))
    sa, sb = a.solve(paper_start), b.solve(paper_start)
    assert not sa.status.startswith("soft") and not sb.status.startswith("soft")
    np.testing.assert_allclose(sa.u, sb.u, atol=1e-2)
    assert sa.cost == pytest.approx(sb.cost, rel=1e-4)


def test_soft_bounds_keep_the_qp_feasible(params):
    # at the pitch bound with a pitch rate beyond its bound: theta_1 = 0.65 whatever the input,
    # and theta_2 >= theta_1 - T * rate_max = 0.44 > 0.35 -> the hard QP is infeasible
    x = hover_state((-5.0, -4.5, -6.5))
    x[4], x[10] = 0.35, 3.0
    mpc = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R)
    sol = mpc.solve(x)
    assert sol.method == "qp" and sol.status.startswith("soft")
    assert np.all(np.isfinite(sol.u))
    assert params.limits.u1_min <= sol.u[0] <= params.limits.u1_max


def test_solver_failure_falls_back_to_clipped_law(paper_start, params):
    opts = MpcOptions(fast_path=False, qp=QpSettings(max_iter=1, polish=False))
    mpc = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R, options=opts)
    sol = mpc.solve(paper_start)
    assert sol.fallback and sol.status.startswith("fallback")
    law = mpc.ue - mpc.gain @ paper_start
    law[0] = np.clip(law[0], params.limits.u1_min, params.limits.u1_max)
    np.testing.assert_allclose(sol.u, law)
    np.testing.assert_array_equal(sol.g, 0.0)


def test_u1_always_within_limits_over_random_states(rng, params):
    mpc = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R)
    for _ in range(30):
        x = np.concatenate([rng.uniform(-20, 20, 3), rng.uniform(-0.3, 0.3, 3),
                            rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)])
        sol = mpc.solve(x, rng.uniform(-5, 5, 3))
        assert np.all(np.isfinite(sol.u))
        assert params.limits.u1_min <= sol.u[0] <= params.limits.u1_max


def test_target_yaw_relinearises_and_tracks(params):
    mpc = MPC()
    x = hover_state((0.0, 0.0, 0.0))
    sol = mpc.solve(x, np.array([1.0, 0.0, 0.0, np.pi / 2]))
    # heading +90 deg: moving toward +x needs a roll (not a pitch) command; yaw error drives U4
    assert sol.u[3] > 0
    assert abs(sol.predicted_states[-1, 5] - np.pi / 2) < abs(0 - np.pi / 2)


def test_set_weights_rebuilds_once(paper_start):
    mpc = MPC()
    k_before, options = mpc.gain.copy(), mpc.options
    mpc.set_weights(TRIAL_AND_ERROR.q, TRIAL_AND_ERROR.r)
    assert not np.allclose(k_before, mpc.gain)
    assert mpc.options == options  # unchanged
    mpc.solve(paper_start)
    form = mpc.formulation
    mpc.solve(paper_start)
    assert mpc.formulation is form  # the QP is not rebuilt per step


@pytest.mark.parametrize(
    "q, r, match",
    [
        (np.ones(11), np.ones(4), "q must have 12"),
        (np.ones(12), np.ones(3), "r must have 4"),
        (-np.ones(12), np.ones(4), "q must be >= 0"),
        (np.ones(12), [1, 1, np.nan, 1], "r must be finite"),
        (np.zeros(12), np.ones(4), "q must not be all zero"),
    ],
)
def test_invalid_weights(q, r, match):
    with pytest.raises(ValueError, match=match):
        MPC(q=q, r=r)
    mpc = MPC()
    with pytest.raises(ValueError, match=match):
        mpc.set_weights(q, r)
    np.testing.assert_array_equal(mpc.q, PAPER_LEARNED.q)  # old weights kept


def test_invalid_state_and_target():
    mpc = MPC()
    with pytest.raises(ValueError, match="x must have shape"):
        mpc.solve(np.zeros(11))
    bad = np.zeros(12)
    bad[2] = np.nan
    with pytest.raises(ValueError, match="x must be finite"):
        mpc.solve(bad)
    with pytest.raises(ValueError, match="target must have shape"):
        mpc.solve(np.zeros(12), np.zeros(2))
    with pytest.raises(ValueError, match="target must be finite"):
        mpc.solve(np.zeros(12), np.array([0, np.inf, 0]))
    with pytest.raises(ValueError, match="solver"):
        MpcOptions(solver="cplex")


def test_dot_in_row_blocks_equals_matmul(rng):
    """The blockwise product used to keep BLAS calls single-threaded is the plain product."""
    from quad_mpc_ros.core.control.condensed import _dot

    shapes = [((360, 120), (120,)), ((360, 120), (120, 12)), ((120, 360), (360, 120)),
              ((5, 3), (3,)), ((1, 20000), (20000, 2))]
    for shape_a, shape_b in shapes:
        a, b = rng.normal(size=shape_a), rng.normal(size=shape_b)
        np.testing.assert_allclose(_dot(a, b), a @ b, rtol=1e-12, atol=1e-10)
    a = rng.normal(size=(360, 120))
    np.testing.assert_allclose(_dot(a.T, a), a.T @ a, rtol=1e-12, atol=1e-10)  # strided view


@pytest.mark.parametrize(
    "weights", [(PAPER_LEARNED.q, PAPER_LEARNED.r), (AGGRESSIVE_Q, AGGRESSIVE_R)]
)
def test_closed_form_step_equals_general_formulas(params, rng, weights):
    """Closed-form steps use precomposed maps; they must equal the formulas applied to G."""
    mpc = MPC(params, *weights)
    prob = mpc.formulation.problem
    checked = 0
    for _ in range(40):
        x = hover_state(rng.uniform(-0.2, 0.2, size=3))
        x[6:9] = rng.normal(scale=0.05, size=3)
        sol = mpc.solve(x)
        if sol.method != "closed_form":
            continue
        checked += 1
        dx0 = mpc.error_state(x, np.zeros(4))
        g = prob.m_unc @ dx0
        assert mpc.formulation.feasible(dx0, g)
        np.testing.assert_allclose(sol.g.ravel(), g, rtol=1e-9, atol=1e-12)
        du = prob.ux @ dx0 + prob.ug @ g
        np.testing.assert_allclose(
            sol.predicted_inputs, mpc.ue + du.reshape(-1, 4), rtol=1e-9, atol=1e-9
        )
        np.testing.assert_allclose(sol.predicted_states.ravel(), prob.sx @ dx0 + prob.sg @ g,
                                   rtol=1e-9, atol=1e-9)
        cost = 0.5 * g @ prob.h @ g + (prob.f @ dx0) @ g + dx0 @ prob.w @ dx0
        assert sol.cost == pytest.approx(cost, rel=1e-9, abs=1e-12)
    assert checked > 10


def test_reset_equals_a_fresh_mpc(paper_start):
    x = paper_start.copy()
    used = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R)
    for _ in range(5):  # leave a warm start and an active set behind
        used.solve(x)
        x[0:3] *= 0.9
    used.reset()
    fresh = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R)
    a, b = used.solve(paper_start), fresh.solve(paper_start)
    assert a.method == b.method == "qp"
    np.testing.assert_array_equal(a.u, b.u)
    assert a.iterations == b.iterations


def test_check_weights_reports_unusable_sets_and_changes_nothing():
    mpc = MPC()
    k = mpc.gain.copy()
    q = np.ones(12)
    q[[5, 11]] = 0.0
    with pytest.raises(ValueError, match="stabilising"):
        mpc.check_weights(q, np.array([10.0, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="stabilising"):
        mpc.set_weights(q, np.array([10.0, 0.0, 0.0, 0.0]))
    mpc.check_weights(TRIAL_AND_ERROR.q, TRIAL_AND_ERROR.r)  # a usable set passes
    np.testing.assert_array_equal(mpc.gain, k)
    np.testing.assert_array_equal(mpc.q, PAPER_LEARNED.q)


# ---- offset-free and references (docs/maths.md §11) ---------------------------------------------


def rollout_cost(mpc: MPC, x0: np.ndarray, ref_states, ref_inputs, d, g: np.ndarray):
    """eq. 8 on the reference by simulating the linear model (independent of the condensed
    matrices): X+ = A X + B dU + E d, dU_k = dU_ref,k - Kcl (X_k - X_ref,k) + g_k."""
    a, b = hover_model(mpc.params, mpc.dt, mpc.options.discretization, mpc._yaw)
    e = disturbance_matrix(mpc.params, mpc.dt, mpc.options.discretization)
    x, cost, states = x0.copy(), 0.0, []
    for k in range(mpc.horizon):
        err = x - ref_states[k]
        du = ref_inputs[k] - mpc.gain @ err + g[k]
        v = du - ref_inputs[k]
        cost += v @ (mpc.r * v)
        x = a @ x + b @ du + e @ d
        states.append(x)
        err = x - ref_states[k + 1]
        cost += err @ (mpc.q * err)
    return cost + err @ mpc.terminal_weight @ err, np.array(states)


def circle_reference(n: int, t0: float = 0.0, dt: float = 0.1) -> Reference:
    from quad_mpc_ros.core.experiments.scenarios import TargetSpec

    return TargetSpec("circle", ((0.0, 0.0, 1.0),), radius=1.5, period=10.0).reference(t0, dt, n)


@pytest.mark.parametrize("q, r", [(PAPER_LEARNED.q, PAPER_LEARNED.r), (AGGRESSIVE_Q, AGGRESSIVE_R)])
def test_constant_reference_equals_fixed_target(paper_start, q, r):
    for x in (paper_start, small_offset_state()):
        a = MPC(q=q, r=r).solve(x, np.array([0.5, 0.0, 0.2, 0.0]))
        b = MPC(q=q, r=r).solve(x, Reference.constant([0.5, 0.0, 0.2, 0.0], 30))
        assert a.method == b.method
        np.testing.assert_allclose(b.u, a.u, rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(b.predicted_states, a.predicted_states, atol=1e-6)
        assert b.cost == pytest.approx(a.cost, rel=1e-9)


def test_zero_disturbance_is_the_paper_step(paper_start):
    a = MPC().solve(paper_start)
    b = MPC(options=MpcOptions(offset_free=True)).solve(paper_start)  # first step: d̂ = 0
    c = MPC().solve(paper_start, disturbance=np.zeros(3))
    for s in (b, c):
        assert np.array_equal(s.u, a.u) and s.cost == a.cost
        assert np.array_equal(s.predicted_states, a.predicted_states)


@pytest.mark.parametrize("reference", ["fixed", "circle"])
def test_offset_step_is_the_optimum_of_the_rolled_out_cost(rng, reference):
    """Closed-form step with d and a reference: its plan equals the linear model rolled out with
    its g, and the rolled-out eq. 8 is stationary there (central differences, quadratic)."""
    mpc = MPC()
    d = np.array([0.7, -0.4, 0.3])
    x = hover_state((1.2, 0.3, 0.9))
    x[6:9] = [0.1, 0.2, 0.0]
    ref = circle_reference(30) if reference == "circle" else Reference.constant([1, 0, 1, 0], 30)
    sol = mpc.solve(x, ref, disturbance=d)
    assert sol.method == "closed_form"
    np.testing.assert_array_equal(sol.disturbance, d)
    rs, ri = reference_states(ref, d, FeedForward(mpc.params, mpc._yaw))
    cost, states = rollout_cost(mpc, x, rs, ri, d, sol.g)
    np.testing.assert_allclose(sol.predicted_states, states, atol=1e-9)
    assert sol.cost == pytest.approx(cost, rel=1e-9)
    np.testing.assert_allclose(sol.u, mpc.ue + ri[0] - mpc.gain @ (x - rs[0]) + sol.g[0],
                               atol=1e-12)
    h = 1e-3
    for _ in range(6):
        dirn = rng.standard_normal(sol.g.shape)
        up = rollout_cost(mpc, x, rs, ri, d, sol.g + h * dirn)[0]
        down = rollout_cost(mpc, x, rs, ri, d, sol.g - h * dirn)[0]
        assert abs(up - down) / (2 * h) < 1e-6 * max(1.0, cost)
        assert up > cost and down > cost


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_fixed_target_closed_form_with_d_is_the_qp_and_the_constant_reference(solver):
    """Toward a fixed target with d, the closed form (the paper step's maps, bounds shifted by
    the steady state) is the QP's optimum when no bound is active, and the step along the same
    target given as a constant reference (its own maps, C = 0)."""
    d = np.array([0.7, -0.4, 0.3])
    x = hover_state((1.2, 0.3, 0.9))
    x[6:9] = [0.1, 0.2, 0.0]
    target = np.array([1.0, 0.0, 1.0, 0.0])
    fast = MPC().solve(x, target, disturbance=d)
    assert fast.method == "closed_form"
    qp = MPC(options=MpcOptions(solver=solver, fast_path=False)).solve(x, target, disturbance=d)
    assert qp.method == "qp"
    np.testing.assert_allclose(fast.u, qp.u, atol=1e-6)
    np.testing.assert_allclose(fast.g, qp.g, atol=1e-6)
    along = MPC().solve(x, Reference.constant(target, 30), disturbance=d)
    assert along.method == "closed_form"
    np.testing.assert_allclose(fast.u, along.u, atol=1e-12)
    np.testing.assert_allclose(fast.predicted_states, along.predicted_states, atol=1e-9)
    assert fast.cost == pytest.approx(along.cost, rel=1e-9)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_qp_bounds_hold_on_absolute_states_with_offsets(paper_start, solver, params):
    mpc = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R, options=MpcOptions(solver=solver))
    d = np.array([4.0, -3.0, -6.0])  # tilt of the steady state ~0.2 rad, thrust offset +6 N
    sol = mpc.solve(paper_start, np.zeros(3), disturbance=d)
    assert sol.method == "qp"
    lim = params.limits
    tol = 2e-3
    assert np.abs(sol.predicted_states[1:, 3:5]).max() <= lim.angle_max + tol
    assert np.abs(sol.predicted_states[1:, 9:12]).max() <= lim.rate_max + tol
    u1 = sol.predicted_inputs[:, 0]
    assert u1.min() >= lim.u1_min - tol and u1.max() <= lim.u1_max + tol
    # the bounds are on the absolute angles: the plan uses the tilt budget asymmetrically
    free = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R, options=MpcOptions(solver=solver))
    plain = free.solve(paper_start)
    assert np.abs(plain.predicted_states[:, 3:5] - sol.predicted_states[:, 3:5]).max() > 1e-2
    ref = circle_reference(30)
    sol2 = mpc.solve(paper_start, ref, disturbance=d)
    assert sol2.method == "qp" and np.isfinite(sol2.u).all()
    assert np.abs(sol2.predicted_states[1:, 3:5]).max() <= lim.angle_max + tol


def test_offset_fallback_is_the_law_around_the_reference(paper_start, params):
    mpc = MPC(q=AGGRESSIVE_Q, r=AGGRESSIVE_R,
              options=MpcOptions(solver="osqp", qp=QpSettings(max_iter=1)))
    d = np.array([1.0, 0.0, -2.0])
    sol = mpc.solve(paper_start, np.zeros(3), disturbance=d)
    assert sol.fallback and np.isfinite(sol.u).all()
    assert params.limits.u1_min <= sol.u[0] <= params.limits.u1_max


def test_reference_checks(paper_start):
    mpc = MPC()
    with pytest.raises(ValueError, match="horizon"):
        mpc.solve(paper_start, Reference.constant(np.zeros(3), 10))
    longer = mpc.solve(paper_start, circle_reference(40))
    again = MPC().solve(paper_start, circle_reference(30))
    np.testing.assert_array_equal(longer.u, again.u)
    with pytest.raises(ValueError, match="disturbance"):
        mpc.solve(paper_start, disturbance=np.array([np.nan, 0, 0]))


def test_prediction_matrices_reuse_powers_of_phi(params):
    from quad_mpc_ros.core.control.condensed import offset_maps, prediction_matrices

    mpc = MPC()
    prob, setup = mpc.formulation.problem, mpc.formulation.setup
    phi = setup.a - setup.b @ setup.k
    pred = prediction_matrices(phi, setup.b, setup.k, 30)
    np.testing.assert_array_equal(pred.sg, prob.sg)
    np.testing.assert_allclose(pred.phi_pow[7], np.linalg.matrix_power(phi, 7), atol=1e-12)
    om = offset_maps(prob.pred, prob.cost_parts, prob.rows, 30)
    # sg = sc blockdiag(B): the affine maps and the perturbation maps agree
    np.testing.assert_allclose(om.sc @ np.kron(np.eye(30), setup.b), prob.sg, atol=1e-12)


def test_formulation_seam_gets_each_kind_of_step(monkeypatch, paper_start):
    """The MPC builds its formulation with make_formulation(setup, options) per weight set and
    heading, and hands it paper steps (solve_regulation) and reference / disturbance steps
    (solve_tracking): the seam a second formulation plugs into."""
    import quad_mpc_ros.core.control.mpc as mpc_module
    from quad_mpc_ros.core.control.dense import DenseFormulation

    calls = []

    class Recording(DenseFormulation):
        def solve_regulation(self, dx0, target, t0):
            calls.append("regulation")
            return super().solve_regulation(dx0, target, t0)

        def solve_tracking(self, tracking, d, t0):
            calls.append("tracking" if tracking.c is None else "reference")
            return super().solve_tracking(tracking, d, t0)

    monkeypatch.setattr(mpc_module, "make_formulation", Recording)
    mpc = MPC()
    assert isinstance(mpc.formulation, Recording) and mpc.formulation.setup.yaw == 0.0
    paper = mpc.solve(paper_start)
    mpc.solve(paper_start, disturbance=np.array([1.0, 0.0, 0.0]))
    mpc.solve(paper_start, circle_reference(30))
    assert calls == ["regulation", "tracking", "reference"]
    np.testing.assert_array_equal(paper.u, MPC().solve(paper_start).u)
    mpc.solve(paper_start, np.array([0.0, 0.0, 0.0, 0.5]))
    assert mpc.formulation.setup.yaw == 0.5  # relinearised: a new formulation
    np.testing.assert_array_equal(mpc.gain, mpc.formulation.setup.k)
