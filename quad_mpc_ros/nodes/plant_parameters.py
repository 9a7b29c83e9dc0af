# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Parameters of ``plant_node`` (quad_plant): declaration and checks (read once at start).

``initial_position`` / ``initial_yaw`` stay live (used by ``reset``, see :func:`initial_pose`).

Plant fidelity (:func:`plant_options`): the plant declares every rotor / motor / envelope /
plant / sensor key of a vehicle file (:data:`PLANT_KEYS`, from core.model.vehicle's ``KEYS``,
the one list) without a default, so a vehicle file's ``/**:`` section configures it as it
configures ``mpc_node``; the keys given, with the model (``vehicle.*``, ``dt``, ``limits.*``),
are checked and turned into :class:`PlantOptions` by core.model.vehicle, exactly as the offline
commands read the file. None given: the paper's plant, bit for bit.

Odometry rate (:func:`sampling`, ``realtime`` only): ``odom_rate`` (Hz, 0 = one sample per
``dt``, the timer of the fixed step), ``odom_jitter``, ``odom_dropout``, ``odom_outage`` /
``odom_outage_at``, ``odom_seed`` and ``odom_latency`` (each published sample held back that
long, rounded to whole samples, stamped with its sample time) make a core.model.sampling
schedule. **Choice:** set in
``lockstep`` mode (whose protocol is one message per ``dt``) they are rejected, not ignored, as
are a jitter, drop-out or gap without an ``odom_rate``: a test that thinks it injects
imperfections must not silently fly a clean stream. The outage is ``odom_outage``, not
``odom_gap``: that name is ``mpc_node``'s gap threshold, and one ``/**:`` file configures both.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter

from ..core.experiments.episode import PAPER_START
from ..core.control.lockstep import LockstepConfig
from ..core.model.fidelity import PlantOptions
from ..core.errors import ConfigError, ValidationError
from ..core.model.params import QuadParams
from ..core.model.sampling import MAX_DROPOUT, MAX_JITTER, SamplingSpec
from ..core.model.vehicle import KEYS, model_parameters, vehicle_from_parameters
from .conversions import seconds_to_ns
from .parameters import NodeParameters, as_choice, as_float, as_float_list, as_int

MODES = ("lockstep", "realtime")
FIDELITY_NAMESPACES = ("rotor.", "motor.", "envelope.", "plant.", "sensor.")
PLANT_KEYS = tuple(k for k in KEYS if k.startswith(FIDELITY_NAMESPACES))
_TYPES = {"float": Parameter.Type.DOUBLE, "vec3": Parameter.Type.DOUBLE_ARRAY,
          "floats8": Parameter.Type.DOUBLE_ARRAY, "floats4": Parameter.Type.DOUBLE_ARRAY,
          "int": Parameter.Type.INTEGER, "bool": Parameter.Type.BOOL, "str": Parameter.Type.STRING}


@dataclass(frozen=True)
class PlantConfig:
    """The read-only parameters of the plant node (units as in plant_node's docstring)."""

    vehicle: QuadParams
    mode: str
    substeps: int
    command_timeout: float
    lockstep: LockstepConfig
    publish_clock: bool
    world_frame: str
    body_frame: str
    hardware_id: str
    wind_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    options: PlantOptions = field(default_factory=PlantOptions)  # the paper's plant
    sampling: SamplingSpec | None = None  # realtime odometry schedule; None: one sample per dt


def declare(params: NodeParameters) -> PlantConfig:
    """Declare every parameter of the plant; the checked read-only ones. Raises ConfigError
    (a ValueError naming the parameter) or a ParameterException."""
    d, node = params.declare, params.node
    vehicle = params.vehicle()  # limits too: the rotor data are checked against u1_max
    options = plant_options(params, vehicle)
    mode = as_choice(d("mode", "lockstep", "lockstep | realtime"), "mode", MODES)
    substeps = as_int(d("substeps", 4, "RK4 sub-steps per dt"), "substeps", 1)
    d("initial_position", [float(v) for v in PAPER_START], "hover position at start and on reset (m)",
      read_only=False)
    d("initial_yaw", 0.0, "heading at start and on reset (rad)", read_only=False)
    initial_pose(params)  # checked now: bad values end the node at start
    timeout = as_float(d("command_timeout", 0.5, "wall-clock s to wait for a command"),
                       "command_timeout", positive=True)
    ints = {name: as_int(d(name, default, doc), name, 0) for name, default, doc in (
        ("max_retries", 2, "lockstep: re-publish a step this often before holding"),
        ("max_steps", 0, "lockstep: pause after this many steps (0 = never)"),
        ("min_subscribers", 0, "lockstep: hold a step until odom has this many subscribers"))}
    lockstep = LockstepConfig(dt_ns=seconds_to_ns(vehicle.dt), command_timeout=timeout, **ints)
    clock = bool(d("publish_clock", True, "lockstep: publish the relative clock topic"))
    world = str(d("world_frame", "world", "odometry frame_id (REP-105: odom, map)"))
    body = str(d("body_frame", "base_link", "odometry child_frame_id"))
    hw = str(d("hardware_id", "", "diagnostics hardware_id ('' = the namespace)"))
    wind = as_float_list(d("wind_force", [0.0, 0.0, 0.0], "constant world-frame force on the "
                           "vehicle (N), e.g. wind; not known to the MPC"), "wind_force", (3,))
    return PlantConfig(vehicle, mode, substeps, timeout, lockstep, clock, world, body,
                       hw or node.get_namespace().strip("/") or node.get_name(), tuple(wind.tolist()),
                       options, sampling(params, mode))


#: (name, default, description) of the odometry-schedule parameters, in SamplingSpec's order.
SAMPLING_PARAMETERS = (
    ("odom_rate", 0.0, "realtime: odometry rate (Hz); 0 = one sample per dt"),
    ("odom_jitter", 0.0, f"realtime: relative jitter of the sampling intervals, [0, {MAX_JITTER}]"),
    ("odom_dropout", 0.0, f"realtime: probability a sample is not published, [0, {MAX_DROPOUT}]"),
    ("odom_outage", 0.0, "realtime: s without published odometry (0 = none)"),
    ("odom_outage_at", 0.0, "realtime: start of odom_outage (s after the episode start)"),
    ("odom_seed", 0, "realtime: seed of the jitter and drop-out draws"),
    ("odom_latency", 0.0, "realtime: s each published sample is held back, rounded to whole "
     "samples (stamp: its sample time)"))


def sampling(params: NodeParameters, mode: str) -> SamplingSpec | None:
    """Declare the odometry-schedule parameters (:data:`SAMPLING_PARAMETERS`); the schedule,
    or None for one sample per dt (``odom_rate`` 0). Raises ConfigError naming the parameter
    (lockstep with any of them set: module docstring)."""
    values: dict[str, float] = {}
    seed = 0
    for name, default, doc in SAMPLING_PARAMETERS:
        value = params.declare(name, default, doc)
        if isinstance(default, int):
            seed = as_int(value, name, 0)
        else:
            values[name] = as_float(value, name, non_negative=True)
    for name, top in (("odom_jitter", MAX_JITTER), ("odom_dropout", MAX_DROPOUT)):
        if values[name] > top:
            raise ConfigError(f"parameter '{name}' must be in [0, {top}], got {values[name]}")
    rate = values.pop("odom_rate")
    set_ = [name for name, v in values.items() if v != 0.0]
    if mode == "lockstep" and (rate > 0.0 or set_):
        raise ConfigError(f"parameter '{'odom_rate' if rate > 0.0 else set_[0]}' applies to "
                          "realtime mode only (lockstep publishes one message per dt)")
    if rate == 0.0:
        if set_:
            raise ConfigError(f"parameter '{set_[0]}' needs odom_rate > 0")
        return None
    try:
        return SamplingSpec(rate, values["odom_jitter"], values["odom_dropout"], values["odom_outage"],
                            values["odom_outage_at"], seed, values["odom_latency"])
    except ValidationError as exc:  # every bound is checked above; kept as a ConfigError anyway
        raise ConfigError(f"odometry schedule (parameters odom_*): {exc}") from None


def plant_options(params: NodeParameters, vehicle: QuadParams) -> PlantOptions:
    """Declare the vehicle file's fidelity keys (:data:`PLANT_KEYS`, read-only, no default:
    unset = not given) and build the PlantOptions of those given on the model ``vehicle``.
    Raises ConfigError (a VehicleError naming the key) or a ParameterException."""
    given = {}
    for key in PLANT_KEYS:
        kind, doc = KEYS[key]
        ptype = _TYPES[kind]
        if ptype in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY):  # integers taken as floats
            value = params.declare_floats(key, ptype, None, doc)
        else:
            desc = ParameterDescriptor(description=doc, read_only=True)
            value = params.node.declare_parameter(key, ptype, desc).value
        if value is not None:
            given[key] = list(value) if kind in ("vec3", "floats8", "floats4") else value
    if not given:
        return PlantOptions()  # the paper's plant
    return vehicle_from_parameters({**model_parameters(vehicle), **given},
                                   f"parameters of {params.node.get_name()}").plant_options


def initial_pose(params: NodeParameters,
                 overrides: Mapping[str, Any] | None = None) -> tuple[np.ndarray, float]:
    """(initial_position (3,) m, initial_yaw rad) from the parameters, or from ``overrides``
    (name -> value, e.g. a parameter change being validated). Raises ConfigError."""
    def get(name: str) -> Any:
        return (overrides or {}).get(name, params.value(name))

    return (as_float_list(get("initial_position"), "initial_position", (3,)),
            as_float(get("initial_yaw"), "initial_yaw"))


def describe(cfg: PlantConfig, position: np.ndarray, yaw: float) -> str:
    """One log line about the configured plant."""
    ls = cfg.lockstep
    return (f"{cfg.mode} plant ({cfg.options.describe()}): dt {cfg.vehicle.dt} s, "
            f"{cfg.substeps} RK4 sub-steps, "
            f"start {position.tolist()} "
            f"yaw {yaw}, command timeout {cfg.command_timeout} s"
            + (f", {ls.max_retries} retries, max_steps {ls.max_steps}" if cfg.mode == "lockstep" else "")
            + (describe_sampling(cfg.sampling) if cfg.sampling is not None else ""))


def describe_sampling(s: SamplingSpec) -> str:
    """The odometry schedule in words, for a plant's start-up line (:func:`describe`; the
    RotorPy driver's)."""
    return (f", odometry at {s.rate:g} Hz (jitter {s.jitter:g}, drop-out {s.dropout:g}"
            + (f", a {s.gap:g} s gap at {s.gap_at:g} s" if s.gap > 0.0 else "")
            + (f", {s.delay_samples} samples ({s.delay_samples / s.rate:g} s) late"
               if s.latency > 0.0 else "")
            + f", seed {s.seed})")
