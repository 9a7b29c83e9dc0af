# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Disturbance Kalman filter (core.estimator) and steady-state targets (core.steady_state)."""
import math

import numpy as np
import pytest

from quad_mpc_ros.core.experiments.episode import hover_state
from quad_mpc_ros.core.errors import ValidationError
from quad_mpc_ros.core.control.estimator import (
    DisturbanceEstimator,
    EstimatorOptions,
    augmented_model,
    disturbance_matrix,
    steady_state_gain,
)
from quad_mpc_ros.core.model.linearize import hover_jacobians, hover_model
from quad_mpc_ros.core.model.params import QuadParams
from quad_mpc_ros.core.control.mpc import MPC, MpcOptions
from quad_mpc_ros.core.experiments.scenarios import Scenario, SensorNoise, Wind, run_scenario
from quad_mpc_ros.core.control.steady_state import FeedForward, steady_state_target
from quad_mpc_ros.core.control.weights import PAPER_LEARNED

Q, R = PAPER_LEARNED.q, PAPER_LEARNED.r
OFFSET_FREE = MpcOptions(offset_free=True)


def kf_recursion_gain(aa, qn, rn, iterations=3000):
    """Steady-state gain of a plain Kalman filter run from P = I (independent of the DARE)."""
    nx = rn.shape[0]
    c = np.zeros((nx, aa.shape[0]))
    c[:, :nx] = np.eye(nx)
    p = np.eye(aa.shape[0])
    for _ in range(iterations):
        gain = p @ c.T @ np.linalg.inv(c @ p @ c.T + rn)
        p_post = (np.eye(aa.shape[0]) - gain @ c) @ p
        p = aa @ p_post @ aa.T + qn
    return p @ c.T @ np.linalg.inv(c @ p @ c.T + rn)


@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_steady_state_gain_equals_plain_kalman_recursion(params, yaw):
    est = DisturbanceEstimator(params, yaw=yaw)
    o = est.options
    ref = kf_recursion_gain(est.aa, o.process_covariance(), o.measurement_covariance())
    np.testing.assert_allclose(est.gain, ref, rtol=1e-6, atol=1e-9)


def test_augmented_model_and_disturbance_matrix(params):
    a, b = hover_model(params)
    e = disturbance_matrix(params, params.dt)
    np.testing.assert_allclose(e[6:9], params.dt / params.m * np.eye(3), rtol=1e-15)
    assert not e[:6].any() and not e[9:].any()
    aa, ba = augmented_model(a, b, e)
    z = np.arange(15.0)
    u = np.array([0.3, -0.1, 0.2, 0.05])
    nxt = aa @ z + ba @ u
    np.testing.assert_allclose(nxt[:12], a @ z[:12] + b @ u + e @ z[12:])
    np.testing.assert_array_equal(nxt[12:], z[12:])
    # zoh: equal to integrating a constant force on the continuous model
    ez = disturbance_matrix(params, params.dt, "zoh")
    ac, _ = hover_jacobians(params)
    n = 2000
    x = np.zeros(12)
    d = np.array([1.0, -2.0, 0.5])
    h = params.dt / n
    for _ in range(n):  # RK4 of x' = Ac x + d/m in the velocity rows
        def f(y):
            out = ac @ y
            out[6:9] += d / params.m
            return out
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(ez @ d, x, atol=1e-12)


def test_undetectable_model_is_reported():
    aa = np.eye(15)
    aa[:12, 12:] = 0.0  # d reaches nothing: not detectable, the DARE has no stabilising answer
    with pytest.raises(ValueError):  # scipy's LinAlgError is a ValueError
        steady_state_gain(aa, np.eye(15) * 1e-4, np.eye(12) * 1e-4)


@pytest.mark.parametrize("method", ["euler", "zoh"])
@pytest.mark.parametrize("yaw", [0.0, 0.9])
def test_steady_state_target_is_an_equilibrium(params, method, yaw):
    a, b = hover_model(params, params.dt, method, yaw)
    e = disturbance_matrix(params, params.dt, method)
    d = np.array([1.2, -0.7, 0.4])
    target = np.array([1.0, -2.0, 3.0, yaw])
    xs, us = steady_state_target(target, d, FeedForward(params, yaw))
    np.testing.assert_allclose(a @ xs + b @ us + e @ d, xs, atol=1e-12)
    np.testing.assert_array_equal(xs[[0, 1, 2, 5]], target)
    assert not xs[6:].any() and not us[1:].any()
    assert us[0] == pytest.approx(-d[2])
    # the nonlinear plant at that tilt and thrust: accelerations cancel (to linearisation order)
    from quad_mpc_ros.core.model.dynamics import state_derivative

    u = np.array([params.hover_thrust, 0, 0, 0]) + us
    acc = state_derivative(xs, u, params, d)[6:9]
    # second order in the tilt (U1 cos phi cos theta vs U1): below 10 % of the force's effect
    assert np.abs(acc).max() < 0.1 * np.linalg.norm(d) / params.m


def test_tilt_of_the_steady_state_is_clipped(params):
    ff = FeedForward(params)
    xs, _ = steady_state_target(np.zeros(4), np.array([50.0, -50.0, 0.0]), ff)
    assert np.abs(xs[3:5]).max() == pytest.approx(0.9 * params.limits.angle_max)


@pytest.mark.parametrize("yaw", [0.0, 0.9])
def test_steady_on_floats_is_the_feed_forward_solve(params, rng, yaw):
    ff = FeedForward(params, yaw)
    for d in [np.zeros(3), *rng.normal(0.0, 2.0, (20, 3)), np.array([50.0, -50.0, 3.0])]:
        phi, theta, du1 = ff.solve(None, None, d).tolist()  # the array path (clip included)
        assert ff.steady(d) == pytest.approx((phi, theta, du1), rel=1e-12, abs=1e-15)
        assert ff.steady(d.tolist()) == ff.steady(d)


def test_tracking_toward_a_fixed_target_builds_its_horizon_arrays_on_demand(params):
    mpc = MPC(params, options=OFFSET_FREE)
    setup, d = mpc.formulation.setup, np.array([0.3, -0.2, 0.5])
    target = np.array([1.0, 2.0, 3.0, 0.0])
    x = hover_state((0.5, 2.5, 2.0))
    tr = mpc._tracker.tracking(x, target, None, d, setup)
    xs, us = steady_state_target(target, d, FeedForward(params))
    np.testing.assert_array_equal(tr.r_states, np.tile(xs, (setup.horizon + 1, 1)))
    np.testing.assert_array_equal(tr.r_inputs, np.tile(us, (setup.horizon, 1)))
    np.testing.assert_array_equal(tr.input0, us)
    assert tr.c is None and tr.steady == (us[0], xs[3], xs[4])
    np.testing.assert_allclose(tr.e0, x - xs, atol=1e-15)


def test_non_finite_measurement_skips_update_and_bounds_hold(params):
    est = DisturbanceEstimator(params)
    x = hover_state((0.0, 0.0, 0.0))
    u = np.array([params.hover_thrust, 0, 0, 0])
    est.update(x, None)
    for _ in range(5):
        est.update(x, u + np.array([1.0, 0, 0, 0]))  # more thrust than the hover model says
    before = est.disturbance
    assert before[2] < 0  # ... is explained as a downward force: the estimate moved
    bad = x.copy()
    bad[7] = math.nan
    assert np.array_equal(est.update(bad, u), before)
    assert np.array_equal(est.update(x, np.array([math.inf, 0, 0, 0])), before)
    assert est.skipped == 2
    wild = x.copy()
    wild[6:9] = 1e6
    for _ in range(3):
        est.update(wild, u)
    assert np.all(np.abs(est.disturbance) <= est.options.max_force)
    assert np.isfinite(est.disturbance).all()
    est.reset()
    assert not est.disturbance.any() and est.state is None and est.skipped == 0
    with pytest.raises(ValidationError):
        est.update(np.zeros(11), u)
    with pytest.raises(ValidationError):
        EstimatorOptions(process_force=0.0)


def test_exact_model_constant_wind_estimate_converges_to_true_force():
    force = np.array([0.8, -0.6, 0.5])
    sc = Scenario("wind", start=(0.5, -0.5, 0.3), wind=Wind(tuple(force)), steps=200)
    res = run_scenario(Q, R, sc, options=OFFSET_FREE)
    d_hat = res.disturbances[-1]
    # within 5 % of |f|; what remains is the thrust lost to the tilt (U1 (1 - cos phi cos theta),
    # second order), which the linear hover model attributes to the disturbance
    assert np.linalg.norm(d_hat - force) <= 0.05 * np.linalg.norm(force)
    np.testing.assert_allclose(d_hat[:2], force[:2], rtol=0.05)
    paper = run_scenario(Q, R, sc)
    assert not paper.disturbances.any()  # paper mode plans with no disturbance


def test_estimate_stays_bounded_with_sensor_noise():
    force = np.array([0.5, 0.3, -0.2])
    sc = Scenario("noisy", start=(0.0, 0.0, 0.0), wind=Wind(tuple(force)),
                  noise=SensorNoise(0.02, 0.005, 0.05, 0.02), steps=300, seed=3)
    res = run_scenario(Q, R, sc, options=OFFSET_FREE)
    assert not res.diverged
    d = res.disturbances[100:]
    assert np.isfinite(d).all()
    assert np.abs(d).max() < 1.5  # noise of 0.05 m/s on velocity: d̂ jitters, within bounds
    np.testing.assert_allclose(d.mean(axis=0), force, atol=0.1)
    assert res.tracking_error[100:].max() < 0.2


def test_mpc_reset_restarts_the_estimate():
    mpc = MPC(q=Q, r=R, options=OFFSET_FREE)
    x = hover_state((0.0, 0.0, 0.0))
    u = mpc.solve(x).u
    x2 = x.copy()
    x2[8] = 0.05  # rose faster than the model predicts
    mpc.solve(x2, applied=u)
    assert mpc.disturbance[2] > 0
    mpc.reset()
    assert not mpc.disturbance.any()
    assert not MPC(q=Q, r=R).disturbance.any() and MPC(q=Q, r=R).estimator is None


# --- measured intervals (odometry at any rate) -------------------------------------------

def _constant_force_run(est, force, h, seconds, params):
    """Feed est the exact hover-model response to a constant world force at interval h."""
    from quad_mpc_ros.core.model.linearize import hover_model
    from quad_mpc_ros.core.control.estimator import disturbance_matrix
    a, b = hover_model(params, h, "zoh")
    e = disturbance_matrix(params, h, "zoh")
    x = np.zeros(12)
    u = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
    est.update(x, None, h)
    for _ in range(int(round(seconds / h))):
        x = a @ x + e @ force
        est.update(x, u, h)
    return est.disturbance


@pytest.mark.parametrize("rate", [10.0, 50.0, 100.0, 250.0])
def test_interval_filter_converges_to_a_constant_force_at_any_rate(rate):
    """The filter on measured intervals finds the same force whatever the odometry rate
    (the fixed-period filter, fed 50 Hz odometry, would see a force 5x too small)."""
    params = QuadParams()
    force = np.array([0.8, -0.5, 1.2])
    est = DisturbanceEstimator(params, 0.1, "zoh")
    d = _constant_force_run(est, force, 1.0 / rate, 8.0, params)
    np.testing.assert_allclose(d, force, rtol=0.02)


def test_interval_none_and_nominal_are_the_fixed_period_filter_bit_for_bit():
    rng = np.random.default_rng(0)
    a, b, c = (DisturbanceEstimator(QuadParams(), 0.1) for _ in range(3))
    u = np.array([18.0, 0.1, -0.1, 0.0])
    for k in range(30):
        x = rng.normal(size=12) * 0.1
        da = a.update(x, None if k == 0 else u)
        db = b.update(x, None if k == 0 else u, 0.1)
        dc = c.update(x, None if k == 0 else u, None)
        assert da.tolist() == db.tolist() == dc.tolist()


def test_interval_model_is_the_exact_discretisation_and_gains_are_gridded():
    est = DisturbanceEstimator(QuadParams(), 0.1, "zoh")
    from scipy.linalg import expm
    from quad_mpc_ros.core.model.linearize import hover_jacobians
    ac, _ = hover_jacobians(QuadParams())
    m = est.model(0.0234)
    np.testing.assert_allclose(m.a, expm(ac * 0.0234), atol=1e-12)
    assert est.model(0.0234) is m  # cached
    # two intervals 1 % apart share one gain (the same grid point)
    assert est.model(0.0236).gain is m.gain
    # semigroup: two steps of h are one step of 2h (zoh, no noise)
    np.testing.assert_allclose(est.model(0.02).a @ est.model(0.02).a, est.model(0.04).a, atol=1e-12)


def test_grid_interval_centre_and_spacing():
    from quad_mpc_ros.core.control.estimator import INTERVAL_GRID, grid_interval
    assert grid_interval(0.1, 0.1) == 0.1
    for h in (0.004, 0.02, 0.13):
        assert abs(grid_interval(h, 0.1) / h - 1.0) <= INTERVAL_GRID / 2 + 1e-12


def test_predict_forward_matches_the_linear_model_and_holds_for_zero_horizon():
    from quad_mpc_ros.core.model.linearize import hover_model
    est = DisturbanceEstimator(QuadParams(), 0.1, "zoh")
    x = np.zeros(12)
    x[6] = 1.0  # 1 m/s east
    u = np.array([QuadParams().hover_thrust + 1.0, 0.0, 0.0, 0.0])
    a, b = hover_model(QuadParams(), 0.03, "zoh")
    ue = np.array([QuadParams().hover_thrust, 0, 0, 0])
    np.testing.assert_allclose(est.predict(x, u, 0.03), a @ x + b @ (u - ue), atol=1e-12)
    assert est.predict(x, u, 0.0).tolist() == x.tolist()
    with pytest.raises(ValueError):
        est.predict(np.full(12, np.nan), u, 0.01)


def test_zero_interval_is_no_update_and_a_negative_one_is_rejected():
    est = DisturbanceEstimator()
    est.update(np.zeros(12), None)
    x = np.zeros(12)
    x[8] = 1.0
    assert est.update(x, np.zeros(4), 0.0).tolist() == [0.0, 0.0, 0.0]
    assert est.state.tolist() == np.zeros(12).tolist()  # the same instant: nothing learnt
    with pytest.raises(ValueError, match="interval"):
        est.update(np.zeros(12), np.zeros(4), -0.01)


def test_restart_keeps_the_disturbance_and_restarts_the_state():
    params = QuadParams()
    est = DisturbanceEstimator(params, 0.1, "zoh")
    d = _constant_force_run(est, np.array([0.5, 0.0, 0.0]), 0.1, 5.0, params)
    est.restart()
    assert est.state is None
    np.testing.assert_array_equal(est.disturbance, d)
    x = np.zeros(12)
    x[0] = 3.0
    np.testing.assert_array_equal(est.update(x, None), d)  # starts from x, d̂ held
    assert est.state[0] == 3.0


def test_euler_interval_model_is_eq_7_at_the_interval():
    """The per-message euler model (built from the continuous one) is hover_model and
    disturbance_matrix at step h."""
    from quad_mpc_ros.core.control.estimator import disturbance_matrix
    est = DisturbanceEstimator(QuadParams(), 0.1, "euler", yaw=0.3)
    m = est.model(0.0173)
    a, b = hover_model(QuadParams(), 0.0173, "euler", 0.3)
    np.testing.assert_allclose(m.a, a, atol=1e-15)
    np.testing.assert_allclose(m.b, b, atol=1e-15)
    np.testing.assert_allclose(m.e, disturbance_matrix(QuadParams(), 0.0173, "euler"), atol=1e-15)
    np.testing.assert_allclose(m.aa[12:, 12:], np.eye(3))


def test_euler_update_on_measured_intervals_is_the_interval_models_filter_step():
    """An "euler" update at an interval other than T (predicted on the continuous model, no
    model built) is the filter step of that interval's model, eq. 7 at step h, to rounding."""
    params = QuadParams()
    est = DisturbanceEstimator(params, 0.1, "euler", yaw=0.2)
    ref = DisturbanceEstimator(params, 0.1, "euler", yaw=0.2)
    rng = np.random.default_rng(3)
    u = np.array([params.hover_thrust + 0.2, 0.01, -0.02, 0.003])
    z = None
    for k in range(40):
        x = rng.normal(size=12) * 0.05
        h = 0.004 * (1.0 + 0.5 * rng.uniform(-1.0, 1.0))
        d = est.update(x, None if k == 0 else u, h)
        if z is None:
            z = np.concatenate([x, np.zeros(3)])
        else:
            m = ref.model(h)
            pred = m.aa @ z + m.ba @ (u - ref.ue)
            innov = x - pred[:12]
            innov[5] = (innov[5] + math.pi) % (2.0 * math.pi) - math.pi
            z = pred + m.gain @ innov
        np.testing.assert_allclose(d, z[12:], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(est.state, z[:12], rtol=1e-12, atol=1e-15)
    assert np.abs(z[12:]).max() > 0.0  # the filter did learn something to compare


def test_update_interval_checks_numpy_and_bad_values():
    est = DisturbanceEstimator()
    est.update(np.zeros(12), None)
    assert est.update(np.zeros(12), np.zeros(4), np.float64(0.004)).shape == (3,)
    for bad in (math.nan, math.inf, -1e-3):
        with pytest.raises(ValueError, match="interval"):
            est.update(np.zeros(12), np.zeros(4), bad)
