# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""A RotorPy ``Multirotor`` (UPenn, PyPI ``rotorpy``) behind the project's conventions.

RotorPy is optional (``requirements-test.txt``); it is imported lazily, and a missing install
raises :class:`RotorPyMissingError` with the install line. Only ``rotorpy.vehicles`` and
``rotorpy.wind`` are used: they need numpy and scipy alone, so ``pip install --no-deps rotorpy``
is enough for this module (RotorPy's other requirements serve its own controllers, learning
environments and plots).

Conventions (checked against RotorPy's own code in test/test_rotorpy_bridge.py):

- RotorPy's state is a dict: ``x`` position (m) and ``v`` velocity (m/s) in the world frame
  (z up: gravity is ``[0, 0, -m g]``), ``q`` the body-to-world attitude as a scalar-last
  quaternion (x, y, z, w: the order of scipy's ``Rotation.from_quat`` and of
  ``geometry_msgs/Quaternion``), ``w`` body rates (rad/s), ``wind`` the world-frame wind
  velocity (m/s), ``rotor_speeds`` (rad/s). World = ENU, body = FLU, as the model's
  (docs/maths.md §1); the model state's ZYX Euler angles and Euler rates come from ``q`` and
  ``w`` through :mod:`quad_mpc_ros.core.model.frames`, i.e. exactly the odometry path of
  ``mpc_node`` (REP-147: body-frame twist).
- ``control_abstraction="cmd_ctbm"`` takes the collective thrust (N) and body moments (N m),
  what ``cmd/wrench`` carries: thrust = U1, moment = (l U2, l U3, U4) (:func:`u_to_ctbm`),
  the model's eq. 5 torques (phi_dd = l U2 / Ix ...). RotorPy allocates them to its rotors,
  clips the rotor speeds to [rotor_speed_min, rotor_speed_max] and filters them with the motor
  time constant ``tau_m``; with ``aero`` it adds parasitic drag, rotor drag and translational
  lift, which the project's model only approximates (:func:`quad_params_from_rotorpy`).
"""
from __future__ import annotations

import copy
import importlib
import math
from collections.abc import Mapping
from types import ModuleType
from typing import Any, Protocol

import numpy as np

from ..core.errors import ConfigError, QuadMpcError
from ..core.infra.validation import finite_array, finite_float, positive_int
from ..core.model import frames
from ..core.model.params import Limits, QuadParams

#: What to install when RotorPy is missing (its pin is in requirements-test.txt).
INSTALL_HINT = ("pip install --no-deps rotorpy==3.0.0 (it needs only numpy and scipy here), "
                "or pip install -r requirements-test.txt")
#: RotorPy vehicles by name -> the module holding their ``quad_params`` dict, or "" for a
#: vehicle RotorPy does not ship, whose dict this module builds (:func:`iris_params`).
VEHICLES = {
    "hummingbird": "rotorpy.vehicles.hummingbird_params",  # AscTec Hummingbird, 0.5 kg
    "crazyflie": "rotorpy.vehicles.crazyflie_params",  # Bitcraze Crazyflie 2.0, 30 g
    "iris": "",  # 3DR Iris of PX4's Gazebo SITL, 1.5 kg: iris_params()
}
#: The explicit ``scipy.integrate.solve_ivp`` methods a RotorPy plant may step with (its
#: ``integrator_kwargs``), RotorPy's default first. RK45 evaluates RotorPy's equations of motion
#: 8 times per accepted step (about 1.6 ms for the Hummingbird here), RK23 4 times: at 250 Hz
#: odometry a realtime driver has 4 ms per sample for both the step and its messages.
INTEGRATORS = ("RK45", "RK23", "DOP853")
#: RotorPy's gravity (hard-coded in its Multirotor), m/s^2.
ROTORPY_G = 9.81
#: Relative size of an off-diagonal inertia product that the diagonal model may ignore.
INERTIA_PRODUCT_TOLERANCE = 1e-3


class RotorPyMissingError(QuadMpcError, ImportError):
    """RotorPy (an optional dependency) is not installed; the message says how to install it."""


class WindProfile(Protocol):
    """A RotorPy wind profile (``rotorpy.wind``): world-frame wind velocity (m/s, (3,)) at time
    t (s) and position (3,) m."""

    def update(self, t: float, position: np.ndarray) -> np.ndarray:
        """Wind velocity (3,) m/s, world frame."""
        ...


def import_rotorpy(module: str = "rotorpy") -> ModuleType:
    """Import ``module`` (a RotorPy module). Raises RotorPyMissingError when RotorPy is absent."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is None or exc.name.split(".")[0] != "rotorpy":
            raise
        raise RotorPyMissingError(f"RotorPy is not installed ({exc}); {INSTALL_HINT}") from None


def vehicle_params(name: str) -> dict[str, Any]:
    """A deep copy of RotorPy's ``quad_params`` dict of vehicle ``name`` (:data:`VEHICLES`).

    Raises ConfigError for an unknown name, RotorPyMissingError without RotorPy.
    """
    if name not in VEHICLES:
        raise ConfigError(f"unknown RotorPy vehicle {name!r}; choose one of {sorted(VEHICLES)}")
    if not VEHICLES[name]:
        return iris_params()
    return copy.deepcopy(import_rotorpy(VEHICLES[name]).quad_params)


def iris_params() -> dict[str, Any]:
    """A RotorPy ``quad_params`` dict of the 3DR Iris, built here (RotorPy ships none) from the
    numbers of PX4's Gazebo SITL model (PX4/PX4-SITL_gazebo-classic, models/iris/iris.sdf.jinja),
    the source of ``config/vehicles/iris.yaml`` too:

    - mass 1.545 kg (base_link 1.5 + imu 0.015 + gps 0.01 + four rotors 0.005), inertia
      base_link's (0.029125, 0.029125, 0.055225 kg m^2);
    - rotors at (0.13, -0.22), (-0.13, 0.20), (0.13, 0.22), (-0.13, -0.20) m, ccw, ccw, cw, cw
      (RotorPy's rotor_directions: the yaw reaction sign, -1 for ccw);
    - k_eta = motorConstant 5.84e-6 N/(rad/s)^2, k_m = momentConstant x k_eta (0.06 m),
      rotor speed 0..1100 rad/s, k_d = rotorDragCoefficient 1.75e-4 kg/rad (Gazebo's in-plane
      force -|w| 1.75e-4 v, RotorPy's -k_d w v);
    - tau_m = 0.025 s: Gazebo filters the rotor speed with timeConstantUp 0.0125 s and
      timeConstantDown 0.025 s; RotorPy has one constant, the slower is taken;
    - no body drag, induced inflow, translational lift or flapping (Gazebo's iris has none);
      rotor_radius 0.127 m (the 10 inch propellers: a RotorPy field its cmd_ctbm path does not use).
    """
    k_eta = 5.84e-6
    pos = [(0.13, -0.22), (-0.13, 0.20), (0.13, 0.22), (-0.13, -0.20)]
    return {
        "mass": 1.545, "Ixx": 0.029125, "Iyy": 0.029125, "Izz": 0.055225,
        "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
        "num_rotors": 4, "rotor_radius": 0.127,
        "rotor_pos": {f"r{i + 1}": np.array([x, y, 0.0]) for i, (x, y) in enumerate(pos)},
        "rotor_directions": np.array([-1, -1, 1, 1]), "rI": np.zeros(3),
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0,
        "k_eta": k_eta, "k_m": 0.06 * k_eta, "k_d": 1.75e-4, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
        "tau_m": 0.025, "rotor_speed_min": 0.0, "rotor_speed_max": 1100.0, "motor_noise_std": 0.0,
        # RotorPy's own low-level loops (other control abstractions; unused with cmd_ctbm)
        "k_w": 1, "k_v": 10, "kp_att": 544, "kd_att": 46.64,
    }


def _need(params: Mapping[str, Any], key: str) -> Any:
    if key not in params:
        raise ConfigError(f"RotorPy params have no {key!r}")
    return params[key]


def rotor_positions(params: Mapping[str, Any]) -> np.ndarray:
    """(n, 3) rotor positions (m, body frame) of a RotorPy params dict. Raises ConfigError."""
    pos = _need(params, "rotor_pos")
    if not isinstance(pos, Mapping) or not pos:
        raise ConfigError("RotorPy params 'rotor_pos' must be a non-empty mapping of positions")
    return finite_array([np.asarray(p, dtype=float) for p in pos.values()], (len(pos), 3), "rotor_pos")


def equivalent_arm_length(params: Mapping[str, Any]) -> float:
    """Arm length l (m) of the model's '+' frame with the torque authority of the vehicle's rotors.

    The model's roll torque is l U2 with U2 = F4 - F2 (eq. 3): rotor forces moved by +-dF give
    2 l dF. The vehicle's rotors at (x_i, y_i), each moved by +-dF in the best direction, give
    sum |y_i| dF (roll) and sum |x_i| dF (pitch). Equal authority: l = sum |y_i| / 2 (roll),
    sum |x_i| / 2 (pitch); the mean of the two is returned (equal for a symmetric frame). For
    an 'x' quadrotor with arms d at 45 degrees this is sqrt(2) d (Hummingbird d = 0.17 m:
    l = 0.2404 m; Crazyflie d = 0.043 m: l = 0.0608 m); for a '+' frame it is d.

    The torque the guidance asks for reaches RotorPy unchanged whatever l is (the wrench carries
    l U2, :func:`u_to_ctbm`): l sets only what one unit of U2 (and of its weight in R) means
    in rotor forces, and with this l a U2 saturates the rotors where the '+' model's would.
    (Reading U2 instead as an 'x' frame's pair difference, (F1 + F4) - (F2 + F3), gives
    l = d / sqrt(2) and a U2 twice this one for the same torque: R then weighs U2 and U3 four
    times more.) Raises ConfigError for rotors that give no roll or pitch authority.
    """
    pos = rotor_positions(params)
    roll, pitch = 0.5 * float(np.abs(pos[:, 1]).sum()), 0.5 * float(np.abs(pos[:, 0]).sum())
    if not (roll > 0 and pitch > 0):
        raise ConfigError(f"rotor positions give no roll/pitch authority: {pos.tolist()}")
    return 0.5 * (roll + pitch)


def hover_rotor_speed(params: Mapping[str, Any], thrust: float | None = None) -> float:
    """Rotor speed (rad/s) at which the n rotors give ``thrust`` (N; default m g) together."""
    n = positive_int(_need(params, "num_rotors"), "num_rotors")
    k_eta = finite_float(_need(params, "k_eta"), "k_eta", strictly_positive=True)
    if thrust is None:
        thrust = float(_need(params, "mass")) * ROTORPY_G
    return math.sqrt(max(float(thrust), 0.0) / (n * k_eta))


def _inertia(params: Mapping[str, Any]) -> tuple[float, float, float]:
    ix, iy, iz = (finite_float(_need(params, k), k, strictly_positive=True) for k in ("Ixx", "Iyy", "Izz"))
    products = [abs(float(params.get(k, 0.0))) for k in ("Ixy", "Ixz", "Iyz")]
    if max(products) > INERTIA_PRODUCT_TOLERANCE * min(ix, iy, iz):
        raise ConfigError(f"inertia products {products} are not negligible: the model's inertia is diagonal")
    return ix, iy, iz


def quad_params_from_rotorpy(params: Mapping[str, Any], dt: float = 0.1, horizon: int = 30,
                             limits: Limits | None = None) -> QuadParams:
    """The MPC's :class:`QuadParams` for a RotorPy vehicle (its ``quad_params`` dict).

    m, ix, iy, iz: mass and inertia diagonal; l: :func:`equivalent_arm_length`; km = k_m / k_eta
    (yaw torque per unit rotor force, m). kd (kg/s): RotorPy's rotor drag -k_d w v_xy and
    induced inflow -k_z w v_z per rotor, linearised at hover (w = hover speed, n rotors):
    (n k_d w, n k_d w, n k_z w); parasitic drag (quadratic) and translational lift have no
    first-order term at hover and are left to the offset-free estimate. Limits: u1 in
    [n k_eta w_min^2, n k_eta w_max^2] (the rotors' thrust range); angle and rate bounds from
    ``limits`` (default: the :class:`Limits` defaults). dt (s), horizon: the MPC's T and N.
    Raises ConfigError for missing or inconsistent values, ValidationError for bad numbers.
    """
    n = positive_int(_need(params, "num_rotors"), "num_rotors")
    k_eta = finite_float(_need(params, "k_eta"), "k_eta", strictly_positive=True)
    k_m = finite_float(_need(params, "k_m"), "k_m", strictly_positive=True)
    w_hover = hover_rotor_speed(params)
    k_d = finite_float(params.get("k_d", 0.0), "k_d", minimum=0.0)
    k_z = finite_float(params.get("k_z", 0.0), "k_z", minimum=0.0)
    w_min = finite_float(_need(params, "rotor_speed_min"), "rotor_speed_min", minimum=0.0)
    w_max = finite_float(_need(params, "rotor_speed_max"), "rotor_speed_max", strictly_positive=True)
    base = Limits() if limits is None else limits
    lim = Limits(base.angle_max, base.rate_max, n * k_eta * w_min ** 2, n * k_eta * w_max ** 2)
    ix, iy, iz = _inertia(params)
    return QuadParams(
        g=ROTORPY_G, m=finite_float(_need(params, "mass"), "mass", strictly_positive=True),
        l=equivalent_arm_length(params), ix=ix, iy=iy, iz=iz,
        kd=(n * k_d * w_hover, n * k_d * w_hover, n * k_z * w_hover), km=k_m / k_eta,
        dt=dt, horizon=horizon, limits=lim)


def u_to_ctbm(u: frames.Vector, arm_length: float) -> dict[str, Any]:
    """U (4,) [U1 (N), U2 (N), U3 (N), U4 (N m)] -> RotorPy's ``cmd_ctbm`` control dict:
    ``cmd_thrust`` = U1 (N), ``cmd_moment`` = (l U2, l U3, U4) (N m, body frame), the fields of
    ``cmd/wrench`` (force.z, torque). Raises ValidationError for a bad shape or non-finite U."""
    v = finite_array(u, (4,), "U")
    return {"cmd_thrust": float(v[0]),
            "cmd_moment": np.array([arm_length * v[1], arm_length * v[2], v[3]])}


def ctbm_to_u(thrust: float, moment: frames.Vector, arm_length: float) -> np.ndarray:
    """Inverse of :func:`u_to_ctbm`: thrust (N), body moment (3,) N m -> U (4,)."""
    m = finite_array(moment, (3,), "moment")
    return np.array([float(thrust), m[0] / arm_length, m[1] / arm_length, m[2]])


def odometry_from_rotorpy(state: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """RotorPy state -> REP-147 odometry (position (3,) m, quaternion (x, y, z, w) normalised,
    body linear velocity R^T v (3,) m/s, body rates (3,) rad/s)."""
    q = np.asarray(state["q"], dtype=float)
    q = q / np.linalg.norm(q)
    euler = frames.quaternion_to_euler(q)
    v_body = frames.world_to_body_velocity(euler, np.asarray(state["v"], dtype=float))
    return np.array(state["x"], dtype=float), q, v_body, np.array(state["w"], dtype=float)


def state_from_rotorpy(state: Mapping[str, Any]) -> np.ndarray:
    """RotorPy state -> model state (12,) [x, y, z, phi, theta, psi (ZYX), xd, yd, zd, phid,
    thetad, psid] through the odometry path (:func:`odometry_from_rotorpy`,
    ``frames.odometry_to_state``). Raises ValidationError at gimbal lock or for a zero quaternion."""
    return frames.odometry_to_state(*odometry_from_rotorpy(state))


def rotorpy_state(position: frames.Vector, yaw: float, rotor_speed: float, n_rotors: int = 4,
                  velocity: frames.Vector = (0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
    """A RotorPy state dict: level attitude with heading ``yaw`` (rad) at ``position`` (3,) m,
    world ``velocity`` (3,) m/s, zero body rates and wind, every rotor at ``rotor_speed`` rad/s."""
    return {"x": finite_array(position, (3,), "position"),
            "v": finite_array(velocity, (3,), "velocity"),
            "q": frames.euler_to_quaternion([0.0, 0.0, finite_float(yaw, "yaw")]),
            "w": np.zeros(3), "wind": np.zeros(3),
            "rotor_speeds": np.full(int(n_rotors), finite_float(rotor_speed, "rotor_speed", minimum=0.0))}


def tilt(state: Mapping[str, Any]) -> float:
    """Angle (rad, in [0, pi]) between the body z axis and the world z axis; nan if not finite."""
    q = np.asarray(state["q"], dtype=float)
    n2 = float(q @ q)
    if not (math.isfinite(n2) and n2 > 0):
        return math.nan
    x, y = q[0], q[1]
    r22 = 1.0 - 2.0 * (x * x + y * y) / n2  # R[2, 2] of the (normalised) quaternion
    return math.acos(max(-1.0, min(1.0, r22)))


class RotorPyPlant:
    """A RotorPy ``Multirotor`` with ``cmd_ctbm`` stepped ``sim_dt`` at a time.

    params: RotorPy ``quad_params`` (copied; e.g. :func:`vehicle_params`, with a changed
    ``mass`` for a mass error); sim_dt: one step (s); wind: a RotorPy wind profile (default: no
    wind), asked before each step at the step's start as RotorPy's ``simulate`` does; aero:
    RotorPy's aerodynamic forces; integrator_kwargs: for ``scipy.integrate.solve_ivp`` (RotorPy's
    default: RK45; :func:`integrator_options`); external_force: a constant world-frame force
    (3,) N on the vehicle (e.g. a known wind force, which RotorPy's wind profiles, velocities,
    give only through its drag model; default none). Starts at rest at the origin with the
    rotors at hover speed (:meth:`reset`). Raises RotorPyMissingError without RotorPy,
    ValidationError for a bad ``sim_dt`` or force.
    """

    def __init__(self, params: Mapping[str, Any], sim_dt: float = 0.01, wind: WindProfile | None = None,
                 aero: bool = True, integrator_kwargs: Mapping[str, Any] | None = None,
                 external_force: frames.Vector | None = None) -> None:
        multirotor = import_rotorpy("rotorpy.vehicles.multirotor")
        self.params = copy.deepcopy(dict(params))
        self.sim_dt = finite_float(sim_dt, "sim_dt", strictly_positive=True)
        self.wind = wind
        self.vehicle = multirotor.Multirotor(
            self.params, initial_state=rotorpy_state((0, 0, 0), 0.0, hover_rotor_speed(self.params),
                                                     self.params["num_rotors"]),
            control_abstraction="cmd_ctbm", aero=aero,
            integrator_kwargs=None if integrator_kwargs is None else dict(integrator_kwargs))
        self.external_force = (np.zeros(3) if external_force is None
                               else finite_array(external_force, (3,), "external force"))
        # RotorPy's equations of motion have one constant world-frame force, the weight
        # (v_dot = (weight + R F_body) / m): a constant external force is added to it
        self.vehicle.weight = np.asarray(self.vehicle.weight, dtype=float) + self.external_force
        self.t = 0.0
        self.state: dict[str, np.ndarray] = {}
        self.reset()

    def reset(self, position: frames.Vector = (0.0, 0.0, 0.0), yaw: float = 0.0,
              rotor_speed: float | None = None) -> None:
        """Rest at ``position`` (3,) m with heading ``yaw`` (rad), time 0; rotors at
        ``rotor_speed`` (rad/s; default: the speed at which they carry the vehicle's weight)."""
        speed = hover_rotor_speed(self.params) if rotor_speed is None else rotor_speed
        self.state = rotorpy_state(position, yaw, speed, self.params["num_rotors"])
        self.state["wind"] = self._wind_at(0.0)
        self.t = 0.0

    def _wind_at(self, t: float) -> np.ndarray:
        if self.wind is None:
            return np.zeros(3)
        return np.asarray(self.wind.update(t, self.state["x"]), dtype=float)

    def step_ctbm(self, thrust: float, moment: frames.Vector) -> dict[str, np.ndarray]:
        """Advance ``sim_dt`` with collective thrust (N) and body moment (3,) N m held; returns
        the new state (also :attr:`state`). Non-finite states propagate (the caller decides)."""
        self.state["wind"] = self._wind_at(self.t)
        control = {"cmd_thrust": float(thrust), "cmd_moment": np.asarray(moment, dtype=float)}
        self.state = self.vehicle.step(self.state, control, self.sim_dt)
        self.t += self.sim_dt
        return self.state

    def advance(self, thrust: float, moment: frames.Vector, duration: float) -> dict[str, np.ndarray]:
        """Advance ``duration`` s (>= 0, e.g. a measured interval) with collective thrust (N) and
        body moment (3,) N m held, in round(duration / sim_dt) (at least one; none for 0) equal
        RotorPy steps, the wind read at each one's start; returns the new state. **Choice:** the
        nearest count, not ceil: RotorPy's adaptive integrator bounds the error inside a step,
        and a measured interval a little over sim_dt (the usual late wake-up at odometry rate
        1 / sim_dt) would otherwise cost two steps, which a realtime driver cannot afford.
        Raises ValidationError for a negative or non-finite duration."""
        d = finite_float(duration, "duration", minimum=0.0)
        n = max(1, round(d / self.sim_dt)) if d > 0.0 else 0
        control = {"cmd_thrust": float(thrust), "cmd_moment": np.asarray(moment, dtype=float)}
        for _ in range(n):
            self.state["wind"] = self._wind_at(self.t)
            self.state = self.vehicle.step(self.state, control, d / n)
            self.t += d / n
        return self.state

    def step(self, u: frames.Vector, arm_length: float) -> dict[str, np.ndarray]:
        """Advance ``sim_dt`` with the model input U (4,) held (:func:`u_to_ctbm`)."""
        c = u_to_ctbm(u, arm_length)
        return self.step_ctbm(c["cmd_thrust"], c["cmd_moment"])

    def odometry(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:func:`odometry_from_rotorpy` of the current state."""
        return odometry_from_rotorpy(self.state)

    def finite(self) -> bool:
        """True while position, velocity, attitude and rates are finite."""
        return all(bool(np.all(np.isfinite(self.state[k]))) for k in ("x", "v", "q", "w"))

    def position(self) -> np.ndarray:
        """(3,) world position (m), a copy."""
        return np.array(self.state["x"], dtype=float)

    def tilt(self) -> float:
        """:func:`tilt` of the current state (rad)."""
        return tilt(self.state)


def integrator_options(method: str) -> dict[str, Any] | None:
    """RotorPyPlant's ``integrator_kwargs`` for a method of :data:`INTEGRATORS`: None for
    RotorPy's default (RK45, its own settings), else ``{"method": method}`` with solve_ivp's
    default tolerances, which RotorPy's default uses too. Raises ConfigError for another name."""
    if method not in INTEGRATORS:
        raise ConfigError(f"integrator must be one of {list(INTEGRATORS)}, got {method!r}")
    return None if method == INTEGRATORS[0] else {"method": method}


def constant_wind(velocity: frames.Vector) -> WindProfile:
    """RotorPy's ``ConstantWind`` with the world-frame wind velocity (3,) m/s."""
    v = finite_array(velocity, (3,), "wind velocity")
    return import_rotorpy("rotorpy.wind.default_winds").ConstantWind(*v.tolist())


def with_mass_scale(params: Mapping[str, Any], scale: float) -> dict[str, Any]:
    """A copy of RotorPy ``params`` with the mass times ``scale`` (> 0); inertia unchanged."""
    out = copy.deepcopy(dict(params))
    out["mass"] = float(_need(params, "mass")) * finite_float(scale, "mass scale", strictly_positive=True)
    return out



def mpc_node_parameters(params: QuadParams) -> dict[str, Any]:
    """``mpc_node`` parameters (``vehicle.*``, ``limits.*``, ``dt``, ``horizon``) that give its
    MPC the model ``params`` (e.g. :func:`quad_params_from_rotorpy`): what a parameter file for
    that vehicle sets, beside the weights."""
    out: dict[str, Any] = {f"vehicle.{k}": float(getattr(params, k))
                           for k in ("g", "m", "l", "ix", "iy", "iz", "km")}
    out["vehicle.kd"] = [float(k) for k in params.kd]
    for k in ("angle_max", "rate_max", "u1_min", "u1_max"):
        out[f"limits.{k}"] = float(getattr(params.limits, k))
    out["dt"], out["horizon"] = float(params.dt), int(params.horizon)
    return out
