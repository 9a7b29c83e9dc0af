"""Dual-mode MPC: closed form vs an independent dynamic-programming solution, bounds, fallback."""
import numpy as np
import pytest

from quad_mpc_ros.core.episode import hover_state
from quad_mpc_ros.core.linearize import hover_model
from quad_mpc_ros.core.mpc import MPC, MpcOptions
from quad_mpc_ros.core.qp import QpSettings
from quad_mpc_ros.core.weights import PAPER_LEARNED, TRIAL_AND_ERROR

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
    unconstrained = mpc._prob.m_unc @ paper_start  # what the plan would be without bounds
    assert np.abs(mpc._prob.cs @ unconstrained + mpc._prob.csx @ paper_start).max() > 0.35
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
    k_before = mpc.gain.copy()
    mpc.set_weights(TRIAL_AND_ERROR.q, TRIAL_AND_ERROR.r)
    assert not np.allclose(k_before, mpc.gain)
    mpc.options  # unchanged
    mpc.solve(paper_start)
    prob = mpc._prob
    mpc.solve(paper_start)
    assert mpc._prob is prob  # the QP is not rebuilt per step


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
    from quad_mpc_ros.core.mpc import _dot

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
    prob = mpc._prob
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
        assert mpc._feasible(prob, dx0, g)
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
