# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Frame conversions (quad_mpc_ros.core.model.frames) against scipy.spatial.transform references."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quad_mpc_ros.core.model import frames
from quad_mpc_ros.core.model.dynamics import state_derivative
from quad_mpc_ros.core.model.params import QuadParams


def _random_euler(rng: np.random.Generator, n: int = 50) -> np.ndarray:
    """(n, 3) ZYX angles away from gimbal lock: phi, psi in (-pi, pi), theta in (-1.4, 1.4)."""
    e = rng.uniform(-math.pi, math.pi, size=(n, 3))
    e[:, 1] = rng.uniform(-1.4, 1.4, size=n)
    return e


def _scipy_rotation(euler: np.ndarray) -> Rotation:
    # intrinsic Z-Y'-X'' (capital letters) = Rz(psi) Ry(theta) Rx(phi)
    return Rotation.from_euler("ZYX", [euler[2], euler[1], euler[0]])


def test_quaternion_matches_scipy(rng):
    for e in _random_euler(rng):
        q = frames.euler_to_quaternion(e)
        ref = _scipy_rotation(e).as_quat()  # (x, y, z, w)
        # q and -q are the same rotation
        assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-12
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)


def test_rotation_matrix_matches_scipy(rng):
    for e in _random_euler(rng):
        np.testing.assert_allclose(
            frames.rotation_matrix(e), _scipy_rotation(e).as_matrix(), atol=1e-13
        )


def test_rotation_matrix_is_the_dynamics_thrust_direction(rng):
    """R_EB's third column is the direction the model's eq. 4 accelerates along."""
    p = QuadParams(kd=(0.0, 0.0, 0.0))
    for e in _random_euler(rng, 10):
        x = np.zeros(12)
        x[3:6] = e
        u1 = 20.0
        acc = state_derivative(x, np.array([u1, 0, 0, 0]), p)[6:9] + np.array([0, 0, p.g])
        np.testing.assert_allclose(acc, frames.rotation_matrix(e)[:, 2] * u1 / p.m, atol=1e-12)


def test_quaternion_to_euler_inverts_and_matches_scipy(rng):
    for e in _random_euler(rng):
        q = _scipy_rotation(e).as_quat()
        np.testing.assert_allclose(frames.quaternion_to_euler(q), e, atol=1e-12)
        # scaled and sign-flipped quaternions are the same rotation
        np.testing.assert_allclose(frames.quaternion_to_euler(-3.0 * q), e, atol=1e-12)
        zyx = Rotation.from_quat(q).as_euler("ZYX")
        np.testing.assert_allclose(frames.quaternion_to_euler(q), zyx[::-1], atol=1e-12)


@pytest.mark.parametrize("bad", [[0, 0, 0, 0], [np.nan, 0, 0, 1], [0, np.inf, 0, 1]])
def test_bad_quaternion_raises(bad):
    with pytest.raises(ValueError, match="quaternion"):
        frames.quaternion_to_euler(bad)


def test_wrong_shapes_raise():
    with pytest.raises(ValueError, match="euler"):
        frames.euler_to_quaternion([0.0, 1.0])
    with pytest.raises(ValueError, match="x must have 12"):
        frames.state_to_odometry(np.zeros(11))


def test_velocity_frames_match_scipy(rng):
    for e in _random_euler(rng):
        v = rng.normal(size=3)
        rot = _scipy_rotation(e)
        np.testing.assert_allclose(frames.world_to_body_velocity(e, v), rot.inv().apply(v), atol=1e-12)
        np.testing.assert_allclose(frames.body_to_world_velocity(e, v), rot.apply(v), atol=1e-12)


def test_body_rates_match_finite_difference_of_scipy_rotation(rng):
    """omega_B from R(t)^T R(t+h) (central difference of the scipy rotation along eta(t))."""
    h = 1e-6
    for e in _random_euler(rng, 30):
        de = rng.normal(size=3)
        before = _scipy_rotation(e - h * de)
        after = _scipy_rotation(e + h * de)
        omega_ref = (before.inv() * after).as_rotvec() / (2 * h)
        # body rates at the midpoint e: the relative rotation is expressed in the body frame
        omega = frames.euler_rates_to_body_rates(e, de)
        np.testing.assert_allclose(omega, omega_ref, atol=1e-6)


def test_euler_rates_round_trip(rng):
    for e in _random_euler(rng):
        de = rng.normal(size=3)
        back = frames.body_rates_to_euler_rates(e, frames.euler_rates_to_body_rates(e, de))
        np.testing.assert_allclose(back, de, atol=1e-10)


def test_gimbal_lock_raises():
    with pytest.raises(ValueError, match="gimbal"):
        frames.body_rates_to_euler_rates([0.0, math.pi / 2, 0.0], [0.1, 0.2, 0.3])


def test_state_round_trip_through_odometry(rng):
    for e in _random_euler(rng):
        x = rng.normal(size=12)
        x[3:6] = e
        pos, quat, v_b, w_b = frames.state_to_odometry(x)
        np.testing.assert_allclose(pos, x[0:3], rtol=0, atol=0)
        back = frames.odometry_to_state(pos, quat, v_b, w_b)
        np.testing.assert_allclose(back, x, atol=1e-12)


def test_odometry_to_state_matches_scipy_and_the_matrix_path(rng):
    # the float path (per message) against scipy's rotation and the numpy matrix functions
    for e in _random_euler(rng):
        quat = _scipy_rotation(e).as_quat()
        v_b, w_b, pos = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        x = frames.odometry_to_state(pos.tolist(), quat.tolist(), v_b.tolist(), w_b.tolist())
        np.testing.assert_array_equal(x[0:3], pos)
        np.testing.assert_allclose(x[3:6], frames.quaternion_to_euler(quat), rtol=0, atol=0)
        np.testing.assert_allclose(x[6:9], _scipy_rotation(x[3:6]).apply(v_b), atol=1e-13)
        np.testing.assert_allclose(x[6:9], frames.body_to_world_velocity(x[3:6], v_b), atol=1e-14)
        np.testing.assert_allclose(x[9:12], frames.body_rates_to_euler_rates(x[3:6], w_b),
                                   rtol=0, atol=0)  # the same float expressions
        floats = frames.state_from_odometry_floats(*pos.tolist(), *quat.tolist(), *v_b.tolist(),
                                                   *w_b.tolist())
        np.testing.assert_array_equal(floats, x)  # the nodes' per-message entry: the same floats


def test_odometry_to_state_raises_at_gimbal_lock_and_for_bad_shapes():
    quat = _scipy_rotation(np.array([0.0, math.pi / 2, 0.0])).as_quat()
    with pytest.raises(ValueError, match="gimbal"):
        frames.odometry_to_state([0.0] * 3, quat, [0.0] * 3, [0.0] * 3)
    with pytest.raises(ValueError, match="v_body"):
        frames.odometry_to_state([0.0] * 3, [0.0, 0.0, 0.0, 1.0], [0.0] * 2, [0.0] * 3)


def test_yaw_wraps_into_pi_range():
    x = np.zeros(12)
    x[5] = 3.5  # beyond pi
    back = frames.odometry_to_state(*frames.state_to_odometry(x))
    assert back[5] == pytest.approx(3.5 - 2 * math.pi, abs=1e-12)
    assert frames.yaw_from_quaternion(frames.euler_to_quaternion([0, 0, 0.7])) == pytest.approx(0.7)
