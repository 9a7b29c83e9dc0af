# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Nonlinear model (eqs. 3-5) against hand-derived values and integration references."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from quad_mpc_ros.core.model.dynamics import mix, state_derivative, step, unmix
from quad_mpc_ros.core.model.params import QuadParams


def test_hover_is_equilibrium(params):
    x = np.zeros(12)
    x[0:3] = [1.0, -2.0, 3.0]
    u = np.array([params.m * params.g, 0, 0, 0])
    np.testing.assert_allclose(state_derivative(x, u, params), np.zeros(12), atol=1e-12)


def test_free_fall_and_drag(params):
    x = np.zeros(12)
    x[6:9] = [1.0, 2.0, -3.0]
    d = state_derivative(x, np.zeros(4), params)
    np.testing.assert_allclose(d[0:3], [1.0, 2.0, -3.0])
    kd = params.kd[0] / params.m
    np.testing.assert_allclose(d[6:9], [-kd * 1.0, -kd * 2.0, -params.g + kd * 3.0])


def test_tilted_thrust_by_hand(params):
    # pitch theta only: thrust tilts toward +x (R_y(theta) [0,0,a] = [a sin, 0, a cos])
    theta, u1 = 0.2, 20.0
    x = np.zeros(12)
    x[4] = theta
    d = state_derivative(x, np.array([u1, 0, 0, 0]), params)
    a = u1 / params.m
    np.testing.assert_allclose(d[6:9], [a * math.sin(theta), 0.0, a * math.cos(theta) - params.g])
    # roll phi only: thrust tilts toward -y
    x = np.zeros(12)
    x[3] = 0.2
    d = state_derivative(x, np.array([u1, 0, 0, 0]), params)
    np.testing.assert_allclose(d[6:9], [0.0, -a * math.sin(0.2), a * math.cos(0.2) - params.g])
    # yaw 90 deg turns the pitch tilt toward +y
    x = np.zeros(12)
    x[4], x[5] = theta, math.pi / 2
    d = state_derivative(x, np.array([u1, 0, 0, 0]), params)
    np.testing.assert_allclose(d[6:8], [0.0, a * math.sin(theta)], atol=1e-12)


def test_rotational_eq5_by_hand(params):
    x = np.zeros(12)
    x[9:12] = [0.5, -0.3, 0.7]
    u = np.array([17.0, 0.2, -0.1, 0.05])
    d = state_derivative(x, u, params)
    p = params
    expect = [
        (p.iy - p.iz) * -0.3 * 0.7 / p.ix + 0.2 * p.l / p.ix,
        (p.iz - p.ix) * 0.5 * 0.7 / p.iy + -0.1 * p.l / p.iy,
        (p.ix - p.iy) * 0.5 * -0.3 / p.iz + 0.05 / p.iz,
    ]
    np.testing.assert_allclose(d[9:12], expect)
    np.testing.assert_allclose(d[3:6], x[9:12])


def test_rk4_matches_scipy_reference(params, rng):
    x0 = np.concatenate([rng.normal(size=3), 0.2 * rng.normal(size=3), rng.normal(size=6) * 0.5])
    u = np.array([19.0, 0.05, -0.03, 0.01])
    ref = solve_ivp(lambda t, x: state_derivative(x, u, params), (0, 0.1), x0,
                    rtol=1e-12, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(step(x0, u, params, 0.1, substeps=4), ref, atol=1e-7)
    # RK4 is 4th order: halving the sub-step cuts the error by about 16
    e1 = np.abs(step(x0, u, params, 0.1, substeps=1) - ref).max()
    e2 = np.abs(step(x0, u, params, 0.1, substeps=2) - ref).max()
    assert 8 < e1 / e2 < 32


def test_external_force_accelerates(params):
    x = np.zeros(12)
    u = np.array([params.m * params.g, 0, 0, 0])
    d = state_derivative(x, u, params, f_ext=np.array([1.79, 0, 0]))
    np.testing.assert_allclose(d[6], 1.0)


def test_mix_unmix_roundtrip_and_eq3(rng):
    f = np.array([1.0, 2.0, 3.0, 4.0])
    u = mix(f, km=0.01)
    np.testing.assert_allclose(u, [10.0, 4.0 - 2.0, 3.0 - 1.0, 0.01 * (-1 + 2 - 3 + 4)])
    for _ in range(10):
        f = rng.uniform(0, 10, 4)
        np.testing.assert_allclose(unmix(mix(f)), f)


@pytest.mark.parametrize("bad", [np.zeros(11), np.zeros((12, 1))])
def test_bad_shapes_raise(bad, params):
    with pytest.raises(ValueError, match="x must have shape"):
        step(bad, np.zeros(4), params)
    with pytest.raises(ValueError, match="u must have shape"):
        state_derivative(np.zeros(12), np.zeros(3), params)
    with pytest.raises(ValueError, match="dt"):
        step(np.zeros(12), np.zeros(4), params, dt=-1.0)
    with pytest.raises(ValueError, match="substeps"):
        step(np.zeros(12), np.zeros(4), params, substeps=0)


def test_params_validation():
    with pytest.raises(ValueError, match="m"):
        QuadParams(m=-1.0)
    with pytest.raises(ValueError, match="kd"):
        QuadParams(kd=(0.1, 0.1))
    p = QuadParams().with_overrides({"m": 2.0, "limits": {"u1_max": 30.0}})
    assert p.m == 2.0 and p.limits.u1_max == 30.0 and QuadParams().m == 1.79


def test_step_equals_rk4_on_state_derivative(params, rng):
    """The hoisted RK4 of ``step`` is textbook RK4 on ``state_derivative`` (eqs. 4-5)."""
    for _ in range(20):
        x = rng.normal(size=12)
        u = rng.normal(size=4) + [params.m * params.g, 0, 0, 0]
        f_ext = rng.normal(size=3)
        dt, substeps = 0.1, int(rng.integers(1, 5))
        h = dt / substeps
        s = x.copy()
        for _ in range(substeps):
            k1 = state_derivative(s, u, params, f_ext)
            k2 = state_derivative(s + 0.5 * h * k1, u, params, f_ext)
            k3 = state_derivative(s + 0.5 * h * k2, u, params, f_ext)
            k4 = state_derivative(s + h * k3, u, params, f_ext)
            s = s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        np.testing.assert_allclose(
            step(x, u, params, dt, substeps, f_ext), s, rtol=1e-13, atol=1e-13
        )


def _textbook_rk4(x, u, params, dt, substeps, f_ext):
    """Textbook RK4 on ``state_derivative`` in numpy (the grouping of the definition)."""
    h = dt / substeps
    s = np.array(x, dtype=float)
    for _ in range(substeps):
        k1 = state_derivative(s, u, params, f_ext)
        k2 = state_derivative(s + 0.5 * h * k1, u, params, f_ext)
        k3 = state_derivative(s + 0.5 * h * k2, u, params, f_ext)
        k4 = state_derivative(s + h * k3, u, params, f_ext)
        s = s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return s


def test_step_is_bitwise_textbook_rk4(params, rng):
    """The inlined RK4 of ``step`` gives bit for bit the textbook RK4 on eqs. 4-5 (so the ROS
    lockstep flight and the offline episode agree to the last digit whatever path they use)."""
    for i in range(300):
        scale = (0.01, 1.0, 10.0)[i % 3]
        x = rng.normal(size=12) * scale
        u = rng.normal(size=4) * [5.0, 1.0, 1.0, 0.1] + [params.m * params.g, 0, 0, 0]
        f_ext = None if i % 2 else rng.normal(size=3)
        dt, substeps = float((0.1, 0.05, 0.01)[i % 3]), int(rng.integers(1, 6))
        ref = _textbook_rk4(x, u, params, dt, substeps, np.zeros(3) if f_ext is None else f_ext)
        got = step(x, u, params, dt, substeps, f_ext)
        assert got.tobytes() == ref.tobytes(), (i, got - ref)


def test_float_plant_is_bitwise_step_along_paper_episode(params):
    """``Plant`` and ``step_floats`` (state kept as floats) reproduce ``step`` bit for bit
    along the paper episode's inputs, and the episode's states are textbook RK4."""
    from quad_mpc_ros.core.model.dynamics import Plant, step_floats
    from quad_mpc_ros.core.experiments.episode import run_episode
    from quad_mpc_ros.core.control.weights import PAPER_LEARNED

    ep = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, steps=60)
    plant = Plant(params, params.dt, 4, x0=ep.states[0])
    floats = ep.states[0].tolist()
    for k, u in enumerate(ep.inputs):
        ref = _textbook_rk4(ep.states[k], u, params, params.dt, 4, np.zeros(3))
        assert ep.states[k + 1].tobytes() == ref.tobytes()
        plant.step(u)
        floats = step_floats(floats, u.tolist(), params, params.dt, 4)
        assert plant.state.tobytes() == ref.tobytes()
        assert np.array(floats).tobytes() == ref.tobytes()


def test_float_plant_validates(params):
    from quad_mpc_ros.core.model.dynamics import Plant

    with pytest.raises(ValueError, match="dt"):
        Plant(params, dt=0.0)
    with pytest.raises(ValueError, match="substeps"):
        Plant(params, substeps=0)
    plant = Plant(params)
    with pytest.raises(ValueError, match="shape"):
        plant.reset(np.zeros(11))
    with pytest.raises(ValueError, match="u must"):
        plant.step(np.zeros(3))
    with pytest.raises(ValueError, match="f_ext"):
        plant.step([17.0, 0.0, 0.0, 0.0], f_ext=np.array([np.nan, 0.0, 0.0]))
    assert plant.step([params.m * params.g, 0.0, 0.0, 0.0])[8] == pytest.approx(0.0, abs=1e-15)


# ---- plant fidelity (core/model/actuators.py, core/model/fidelity.py) ----------------------
from quad_mpc_ros.core.control.weights import PAPER_LEARNED  # noqa: E402
from quad_mpc_ros.core.experiments.episode import run_episode  # noqa: E402
from quad_mpc_ros.core.experiments.scenarios import Scenario, Wind, run_scenario, scenario_from_dict  # noqa: E402
from quad_mpc_ros.core.model.actuators import (  # noqa: E402
    Mixer,
    RotorGeometry,
    saturate_envelope,
    saturate_rotors,
)
from quad_mpc_ros.core.model.dynamics import Plant, mixing_matrix  # noqa: E402
from quad_mpc_ros.core.model.fidelity import (  # noqa: E402
    PlantOptions,
    SensorModel,
    fidelity_derivative,
)

NO_DRAG = QuadParams(kd=(0.0, 0.0, 0.0))
IRIS = RotorGeometry(((0.13, -0.22), (-0.13, 0.2), (0.13, 0.22), (-0.13, -0.2)), (-1, -1, 1, 1))


def _fly(plant: Plant, inputs, **step_kw) -> np.ndarray:
    return np.array([list(plant.step(u, **step_kw)) for u in inputs])


def test_inactive_options_are_the_paper_plant_bit_for_bit(params, rng, paper_start):
    inputs = [np.array([params.m * params.g, 0, 0, 0]) + rng.normal(size=4) * [2, 0.1, 0.1, 0.01]
              for _ in range(20)]
    ref = _fly(Plant(params, x0=paper_start), inputs)
    same = Plant(params, x0=paper_start, options=PlantOptions(geometry=IRIS, priority="attitude"))
    np.testing.assert_array_equal(_fly(same, inputs), ref)
    np.testing.assert_array_equal(same.observe(), same.state)  # no sensor model: the truth
    assert same.rotor_thrusts is None
    # ... and the paper's episode cost
    res = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, plant_options=PlantOptions())
    assert res.cost == pytest.approx(1764.924844179746, rel=1e-12, abs=0)


def test_extended_plant_without_effects_is_eqs_4_5(params, rng, paper_start):
    # active options (limits that never bind) take the extended integrator: the same motion
    inputs = [np.array([params.m * params.g, 0, 0, 0]) + rng.normal(size=4) * [2, 0.1, 0.1, 0.01]
              for _ in range(20)]
    ref = _fly(Plant(params, x0=paper_start), inputs)
    wide = Plant(params, x0=paper_start, options=PlantOptions(rotor_limits=(-1e6, 1e6)))
    np.testing.assert_allclose(_fly(wide, inputs), ref, rtol=0, atol=1e-10)
    for _ in range(5):
        x = rng.normal(size=12)
        u = rng.normal(size=4) + [17.0, 0, 0, 0]
        got = fidelity_derivative(x.tolist(), u.tolist(), params, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        np.testing.assert_allclose(got, state_derivative(x, u, params), rtol=1e-13, atol=1e-13)


def test_plus_layout_is_eq_3_and_x_layout_by_torques():
    km, l = 0.02, 0.25  # noqa: E741
    np.testing.assert_array_equal(RotorGeometry.layout("plus", l).matrix(l, km), mixing_matrix(km))
    m = RotorGeometry.layout("x", l).matrix(l, km)
    f = np.array([1.0, 2.0, 3.0, 4.0])  # front-left, front-right, rear-right, rear-left
    pos = np.array([[l, l], [l, -l], [-l, -l], [-l, l]])
    tau = np.cross(np.column_stack([pos, np.zeros(4)]), np.column_stack([np.zeros((4, 2)), f])).sum(axis=0)
    u = m @ f
    np.testing.assert_allclose([u[0], l * u[1], l * u[2]], [f.sum(), tau[0], tau[1]], rtol=1e-14)
    np.testing.assert_allclose(np.linalg.inv(m) @ u, f, rtol=1e-12)


def test_motor_lag_step_response_is_the_analytic_exponential():
    p, tau, dt, delta = NO_DRAG, 0.05, 0.02, 1.5
    plant = Plant(p, dt, substeps=4, options=PlantOptions(motor_tau=tau))
    hover = p.m * p.g
    np.testing.assert_allclose(plant.rotor_thrusts, [hover / 4] * 4, rtol=1e-15)
    u = np.array([hover + delta, 0.0, 0.0, 0.0])
    for k in range(1, 26):
        s = plant.step(u)
        t = k * dt
        decay = math.exp(-t / tau)
        np.testing.assert_allclose(plant.rotor_thrusts, (hover + delta * (1 - decay)) / 4, rtol=1e-12)
        # z'' = delta (1 - e^-t/tau) / m: integrated twice by hand
        vz = delta / p.m * (t - tau * (1 - decay))
        z = delta / p.m * (t * t / 2 - tau * t + tau * tau * (1 - decay))
        assert s[8] == pytest.approx(vz, rel=1e-6)
        assert s[2] == pytest.approx(z, rel=1e-5)
    # falling thrust uses tau_down; a lag far shorter than a sub-step stays stable
    down = Plant(p, dt, options=PlantOptions(motor_tau=0.01, motor_tau_down=0.04))
    down.step(np.array([hover - delta, 0, 0, 0]))
    np.testing.assert_allclose(down.rotor_thrusts, (hover - delta * (1 - math.exp(-dt / 0.04))) / 4)
    stiff = Plant(p, dt, options=PlantOptions(motor_tau=1e-5))
    stiff.step(u)
    np.testing.assert_allclose(stiff.rotor_thrusts, (hover + delta) / 4, rtol=1e-12)


def _feasible(mixer: Mixer, u, lo, hi, tol=1e-9) -> np.ndarray:
    """Whether each input (..., 4) is realisable by rotor thrusts in [lo, hi] (vectorised)."""
    f = np.asarray(u, dtype=float) @ mixer.m_inv.T
    return np.all((f >= lo - tol) & (f <= hi + tol), axis=-1)


def _grid_inputs(u1, a, u, b=0.0) -> np.ndarray:
    """Inputs (..., 4) [u1, a U2, a U3, b U4] over broadcast arrays u1, a, b."""
    u1, a, b = np.broadcast_arrays(np.asarray(u1, float), np.asarray(a, float), np.asarray(b, float))
    return np.stack([u1, a * u[1], a * u[2], b * u[3]], axis=-1)


@pytest.mark.parametrize("geometry", [RotorGeometry.layout("plus", 0.3), RotorGeometry.layout("x", 0.2),
                                      IRIS])
def test_thrust_first_saturation_against_brute_force(geometry, rng):
    lo, hi, l, km = 0.0, 5.0, 0.21, 0.05  # noqa: E741
    mixer = Mixer.of(geometry, l, km)
    grid = np.linspace(0.0, 1.0, 2001)
    saturated = 0
    for _ in range(60):
        u = np.array([rng.uniform(-2, 24), *rng.normal(scale=[8, 8, 1.5])])
        f = saturate_rotors(u, mixer, lo, hi, "thrust")
        assert np.all(f >= lo) and np.all(f <= hi)
        got = mixer.inputs(f)
        if _feasible(mixer, u, lo, hi):
            np.testing.assert_allclose(got, u, atol=1e-9)
            continue
        saturated += 1
        u1 = min(max(u[0], 4 * lo), 4 * hi)
        assert got[0] == pytest.approx(u1, abs=1e-9)  # the collective first
        a = got[1] / u[1]
        assert got[2] == pytest.approx(a * u[2], abs=1e-9)  # roll/pitch scaled together
        best_a = grid[_feasible(mixer, _grid_inputs(u1, grid, u), lo, hi)].max()
        assert best_a - 1e-9 <= a <= best_a + grid[1]  # the largest roll/pitch that fits
        b = got[3] / u[3]
        best_b = grid[_feasible(mixer, _grid_inputs(u1, a, u, grid), lo, hi)].max()
        assert best_b - 1e-6 <= b <= best_b + grid[1] + 1e-9  # then the largest yaw
    assert saturated > 20


def test_attitude_first_saturation_against_brute_force(rng):
    lo, hi = 0.1, 4.0
    mixer = Mixer.of(RotorGeometry.layout("x", 0.2), 0.2, 0.03)
    grid = np.linspace(0.0, 1.0, 401)[:, None]
    u1s = np.linspace(4 * lo, 4 * hi, 801)[None, :]
    saturated = 0
    for _ in range(30):
        u = np.array([rng.uniform(0, 18), *rng.normal(scale=[12, 12, 1.0])])
        f = saturate_rotors(u, mixer, lo, hi, "attitude")
        got = mixer.inputs(f)
        if _feasible(mixer, u, lo, hi):
            np.testing.assert_allclose(got, u, atol=1e-9)
            continue
        saturated += 1
        a = got[1] / u[1]
        assert got[2] == pytest.approx(a * u[2], abs=1e-9)
        fits = _feasible(mixer, _grid_inputs(u1s, grid, u), lo, hi)  # (a, u1) grid
        best_a = grid[fits.any(axis=1), 0].max()
        assert best_a - 1e-9 <= a <= best_a + grid[1, 0]  # roll/pitch first, at any collective
        ok = _feasible(mixer, _grid_inputs(u1s[0], a, u), lo, hi, tol=1e-7)
        nearest = np.abs(u1s[0][ok] - u[0]).min()
        assert abs(got[0] - u[0]) <= nearest + 1e-7  # then the collective nearest the command
        assert _feasible(mixer, [got[0], a * u[1], a * u[2], 0.0], lo, hi)
        b = got[3] / u[3]
        best_b = grid[_feasible(mixer, _grid_inputs(got[0], a, u, grid[:, 0]), lo, hi), 0].max()
        assert best_b - 1e-6 <= b <= best_b + grid[1, 0] + 1e-9  # then the largest yaw
    assert saturated > 10


def test_envelope_saturation_keeps_the_torque_direction():
    u = saturate_envelope(np.array([50.0, 10.0, -5.0, 3.0]), (0.0, 30.0), (1.0, 2.0, 0.5), 0.2)
    # tau_x = 2.0 > 1.0: both roll and pitch halved; yaw clipped; thrust clamped
    np.testing.assert_allclose(u, [30.0, 5.0, -2.5, 0.5])
    inside = np.array([10.0, 1.0, 1.0, 0.1])
    np.testing.assert_array_equal(saturate_envelope(inside, (0.0, 30.0), (1.0, 2.0, 0.5), 0.2), inside)


def test_saturated_plant_applies_the_saturated_thrusts(params):
    opts = PlantOptions(rotor_limits=(0.0, 6.0))
    plant = Plant(params, options=opts)
    u = np.array([params.m * params.g, 20.0, 0.0, 0.0])  # F4 - F2 = 20 N: beyond 6 N rotors
    f = saturate_rotors(u, Mixer.of(RotorGeometry.layout("plus", params.l), params.l, params.km), 0.0, 6.0)
    applied = mixing_matrix(params.km) @ f
    ref = step(np.zeros(12), applied, params)
    np.testing.assert_allclose(plant.step(u), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(plant.rotor_thrusts, f)


def test_rotor_drag_jacobian_by_finite_differences(params, rng):
    from scipy.spatial.transform import Rotation

    k = 0.4
    for _ in range(4):
        x = rng.normal(size=12) * [1, 1, 1, 0.3, 0.3, 1, 1, 1, 1, 1, 1, 1]
        u = [17.0, 0.1, -0.1, 0.01]
        # body z axis in the world: R_EB = Rz(psi) Ry(theta) Rx(phi) (eq. 4), from scipy
        b3 = Rotation.from_euler("ZYX", [x[5], x[4], x[3]]).as_matrix()[:, 2]
        jac = np.empty((3, 3))
        for j in range(3):
            e = np.zeros(12)
            e[6 + j] = 1e-6
            fp = fidelity_derivative((x + e).tolist(), u, params, k, (0, 0, 0), (0, 0, 0))
            fm = fidelity_derivative((x - e).tolist(), u, params, k, (0, 0, 0), (0, 0, 0))
            jac[:, j] = (np.array(fp[6:9]) - np.array(fm[6:9])) / 2e-6
        expect = -(np.diag(params.kd) + k * (np.eye(3) - np.outer(b3, b3))) / params.m
        np.testing.assert_allclose(jac, expect, atol=1e-7)


def test_rotor_drag_decays_a_level_glide_exponentially():
    p, k, v0 = NO_DRAG, 0.3, 2.0
    x0 = np.r_[np.zeros(6), v0, -v0, 0.0, np.zeros(3)]
    plant = Plant(p, 0.1, options=PlantOptions(rotor_drag=k), x0=x0)
    for n in range(1, 31):
        s = plant.step(np.array([p.m * p.g, 0, 0, 0]))
        decay = math.exp(-k * n * 0.1 / p.m)
        assert s[6] == pytest.approx(v0 * decay, rel=1e-7)
        assert s[7] == pytest.approx(-v0 * decay, rel=1e-7)
        assert s[8] == pytest.approx(0.0, abs=1e-12)  # along the rotor axis: no rotor drag


def test_wind_velocity_equals_its_force_at_hover(params):
    w, k = np.array([3.0, -2.0, 0.5]), 0.2
    hold = np.array([params.m * params.g, 0, 0, 0])
    by_velocity = Plant(params, options=PlantOptions(rotor_drag=k, wind_velocity=tuple(w)))
    force = np.array(params.kd) * w + k * np.array([w[0], w[1], 0.0])
    by_force = Plant(params, options=PlantOptions(rotor_drag=k))
    a = _fly(by_velocity, [hold] * 20)
    b = _fly(by_force, [hold] * 20, f_ext=force)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert abs(a[-1, 0]) > 0.1  # the wind did move it
    # eq. 4's drag is world-frame: with no rotor drag a wind velocity is a force Kd w at any
    # attitude, so a whole closed-loop episode matches
    q, r = PAPER_LEARNED.q, PAPER_LEARNED.r
    wind_v = run_scenario(q, r, Scenario("v", steps=40, wind=Wind(velocity=(3.0, -2.0, 0.5))))
    wind_f = run_scenario(q, r, Scenario("f", steps=40, wind=Wind(force=tuple(np.array(params.kd) * w))))
    np.testing.assert_allclose(wind_v.states, wind_f.states, rtol=0, atol=1e-9)
    sc = Scenario("v", wind=Wind((0.1, 0.0, 0.0), 0.2, (1.0, 2.0, 0.0)))
    assert scenario_from_dict(sc.to_dict()) == sc
    assert "velocity" not in Scenario().to_dict()["wind"]  # older suites' form unchanged


def test_sensor_delay_and_noise(params, rng):
    delayed = Plant(params, options=PlantOptions(sensor=SensorModel(delay_steps=3)))
    truth = [delayed.state]
    for _ in range(8):
        delayed.step(np.array([params.m * params.g + 1.0, 0.1, 0, 0]))
        truth.append(delayed.state)
        np.testing.assert_array_equal(delayed.observe(), truth[max(0, len(truth) - 1 - 3)])
    std = SensorModel(position_std=0.02, angle_std=0.005, velocity_std=0.05, rate_std=0.01, seed=7)
    noisy = Plant(params, options=PlantOptions(sensor=std))
    draws = np.array([noisy.observe() for _ in range(4000)])
    np.testing.assert_allclose(draws.std(axis=0), std.std_vector(), rtol=0.06)
    np.testing.assert_allclose(draws.mean(axis=0), 0.0, atol=4 * std.std_vector().max() / math.sqrt(4000))
    noisy.reset(np.zeros(12))
    np.testing.assert_array_equal(noisy.observe(), draws[0])  # reseeded: reproducible


def test_episode_sees_the_observation_but_scores_the_truth(params, paper_start):
    opts = PlantOptions(sensor=SensorModel(delay_steps=2))
    res = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, steps=30, plant_options=opts)
    plain = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, steps=30)
    # the first three commands are planned on the start state (held by the delay line)
    np.testing.assert_array_equal(res.inputs[0], plain.inputs[0])
    np.testing.assert_array_equal(res.inputs[1:3], res.inputs[[0, 0]])
    assert not np.allclose(res.inputs[3], res.inputs[0])
    # the recorded states are the plant's true ones
    np.testing.assert_array_equal(res.states[1], step(paper_start, res.inputs[0], params))
    assert res.cost != plain.cost


def test_plant_options_reject_bad_values():
    for kw in ({"rotor_limits": (5.0, 1.0)}, {"motor_tau": -0.1}, {"rotor_drag": math.nan},
               {"thrust_range": (0.0, 10.0)}, {"priority": "yaw"},
               {"rotor_limits": (0.0, 1.0), "thrust_range": (0, 4), "torque_max": (1, 1, 1)},
               {"motor_tau_down": 0.1}):
        with pytest.raises(ValueError):
            PlantOptions(**kw)
    with pytest.raises(ValueError):
        RotorGeometry(((1, 0), (2, 0), (-1, 0), (-2, 0)), (1, -1, 1, -1))  # no roll arm: singular


def test_advance_over_any_interval(params, rng, paper_start):
    """``Plant.advance``: an interval of dt is ``step`` bit for bit; another interval h is
    ceil(h / (dt/substeps)) equal RK4 sub-steps (``dynamics.step`` with that count); a chain of
    irregular intervals agrees with a fine reference (scipy) over the same total time."""
    u = np.array([params.hover_thrust + 0.4, 0.01, -0.02, 0.003])
    a, b = Plant(params, x0=paper_start), Plant(params, x0=paper_start)
    for _ in range(5):
        assert np.array(a.advance(u, params.dt)).tobytes() == np.array(b.step(u)).tobytes()
    for h, n in ((0.004, 1), (0.03, 2), (0.025, 1), (0.26, 11)):
        x0 = a.state
        assert a.advance(u, h) == step(x0, u, params, h, n).tolist()
    hs = rng.uniform(0.005, 0.05, 40)
    plant = Plant(params, x0=paper_start)
    for h in hs:
        plant.advance(u, float(h))
    ref = solve_ivp(lambda t, x: state_derivative(x, u, params), (0.0, float(hs.sum())), paper_start,
                    rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(plant.state, ref.y[:, -1], atol=1e-7)
    for bad in (0.0, -0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match="interval"):
            plant.advance(u, bad)


def test_advance_with_motor_lag_matches_steps_of_the_same_length():
    """With actuator dynamics the interval path integrates the same model: advance(h) twice is
    step() twice for a plant whose dt is h."""
    p = NO_DRAG
    opts = PlantOptions(motor_tau=0.05)
    u = np.array([p.m * p.g + 1.0, 0.0, 0.0, 0.0])
    a, b = Plant(p, 0.1, 4, options=opts), Plant(p, 0.02, 1, options=opts)
    a.advance(u, 0.02)
    b.step(u)
    assert a.floats == b.floats
    np.testing.assert_array_equal(a.rotor_thrusts, b.rotor_thrusts)
