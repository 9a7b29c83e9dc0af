#!/usr/bin/env python3
# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""A RotorPy vehicle (UPenn's simulator, optional) behind ``odom`` / ``cmd/wrench``: node ``rotorpy_plant``.

Usage::

    python tools/rotorpy_driver.py [--ros-args -p vehicle:=hummingbird -p mode:=lockstep ...]
    python tools/rotorpy_driver.py --mpc-params hummingbird [--dt 0.1] > hummingbird_mpc.yaml

The second form prints an ``mpc_node`` parameter file (``vehicle.*``, ``limits.*``, ``dt``,
``horizon`` from the project's vehicle file ``config/vehicles/<vehicle>.yaml``) for that vehicle and exits.

It stands where a real vehicle's driver stands, so it uses only the guidance's public interface:
publishes ``odom`` (nav_msgs/Odometry, REP-147: pose in ``world_frame``, body-frame twist;
best effort like a sensor driver unless ``odom_reliable``) and, in lockstep, the relative
``clock``; subscribes ``cmd/wrench`` (geometry_msgs/WrenchStamped, body frame): ``force.z`` is
RotorPy's collective thrust, ``torque`` its body moments (``cmd_ctbm``); non-finite ones are
rejected and counted. Service ``reset`` (std_srvs/Trigger): rest at ``initial_position`` /
``initial_yaw``, step 0, sim time 0.

``mode`` lockstep (default; the protocol of quad_mpc_ros.core.control.lockstep): step k is
stamped k*dt; the driver publishes it, waits for the command stamped k*dt, holds it over dt
(``dt / sim_dt`` RotorPy steps) and publishes k+1; a missing command is retried
``max_retries`` times, then the last one is held. ``realtime``: a wall timer steps RotorPy every
``sim_dt`` with the latest command (older than ``command_timeout``: hover thrust, zero moments)
and publishes odometry every dt, stamped with the node clock. With ``odom_rate`` > 0 (realtime
only) the samples follow a core.model.sampling schedule instead, with plant_node's parameters
and checks (``odom_rate`` Hz, ``odom_jitter``, ``odom_dropout``, ``odom_outage`` s at
``odom_outage_at`` s, ``odom_seed``, ``odom_latency`` s each published sample is held back;
docs/maths.md §11.4): each sample integrates the *measured* node-clock interval since the
previous one with the commands in force over it, each from its
arrival (RotorPy steps of about ``sim_dt``: RotorPyPlant.advance; a command arriving less than
``sim_dt`` / 2 after the previous sample or command flies that span too), is stamped with its
node-clock time, and is published unless the schedule loses it; the timer is re-armed per
sample for the next one's schedule time (:class:`SampleClock`, as plant_node does), so a late
wake-up is a longer interval, never a wrong stamp or a slower stream.

Parameters (read-only): ``vehicle`` (hummingbird | crazyflie), ``mode``, ``dt`` (0.1 s),
``sim_dt`` (0.01 s), ``initial_position`` ([0, 0, 1] m), ``initial_yaw`` (rad), ``wind`` (world
wind velocity, m/s: RotorPy's ConstantWind, through its drag model), ``wind_force`` (a constant
world-frame force on the vehicle, N, not known to the MPC: plant_node's parameter, so the force a
disturbance estimate should find is known), ``mass_scale`` (RotorPy mass / published mass),
``aero`` (true), ``command_timeout`` (0.5 wall s), ``max_retries`` (2), ``max_steps`` (0 = never
pause), ``min_subscribers`` (0), ``publish_clock`` (true), ``odom_reliable`` (false),
``world_frame`` (world), ``body_frame`` (base_link), ``integrator`` (RK45, RotorPy's default:
the ``scipy.integrate.solve_ivp`` method of each RotorPy step, one of
quad_mpc_ros.sim.rotorpy_plant.INTEGRATORS; RK23 costs half as much per step, which a realtime
driver at 250 Hz odometry needs on a slow machine), ``odom_*`` (above; 0 = off).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from quad_mpc_ros import names
from quad_mpc_ros.core.control.lockstep import Action, CommandHold, Lockstep, LockstepConfig, Phase, Verdict
from quad_mpc_ros.core.control.weights import parameter_key
from quad_mpc_ros.core.model.sampling import DelayLine, SampleClock, SamplingSpec
from quad_mpc_ros.core.model.vehicle import resolve_vehicle
from quad_mpc_ros.nodes.parameters import NodeParameters
from quad_mpc_ros.nodes.plant_parameters import describe_sampling, sampling
from quad_mpc_ros.nodes.process import NodeProgram, run_node
from quad_mpc_ros.sim import rotorpy_plant as rp

NODE_NAME = "rotorpy_plant"
MODES = ("lockstep", "realtime")
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


def odom_qos(reliable: bool) -> QoSProfile:
    """Odometry publisher QoS: best effort (a sensor driver's) or reliable, keep-last 10."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, durability=DurabilityPolicy.VOLATILE,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds (>= 0) -> builtin_interfaces/Time."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nsec)


def stamp_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass(frozen=True)
class DriverConfig:
    """The driver's parameters (module doc), checked."""

    vehicle: str
    mode: str
    dt: float
    sim_dt: float
    initial_position: tuple[float, float, float]
    initial_yaw: float
    wind: tuple[float, float, float]
    wind_force: tuple[float, float, float]
    mass_scale: float
    aero: bool
    lockstep: LockstepConfig
    publish_clock: bool
    odom_reliable: bool
    world_frame: str
    body_frame: str
    integrator: str = rp.INTEGRATORS[0]  # RotorPy's step method (rp.INTEGRATORS)
    sampling: SamplingSpec | None = None  # realtime odometry schedule; None: one sample per dt

    @property
    def substeps(self) -> int:
        """RotorPy steps per dt; ValueError unless dt is a multiple of sim_dt."""
        k = round(self.dt / self.sim_dt)
        if k < 1 or abs(self.dt / self.sim_dt - k) > 1e-9 * k:
            raise ValueError(f"dt {self.dt} s is not a multiple of sim_dt {self.sim_dt} s")
        return int(k)


_DEFAULTS: dict[str, Any] = {
    "vehicle": "hummingbird", "mode": "lockstep", "dt": 0.1, "sim_dt": 0.01,
    "initial_position": [0.0, 0.0, 1.0], "initial_yaw": 0.0, "wind": [0.0, 0.0, 0.0],
    "wind_force": [0.0, 0.0, 0.0], "mass_scale": 1.0, "aero": True, "command_timeout": 0.5,
    "max_retries": 2, "max_steps": 0, "min_subscribers": 0,
    "publish_clock": True, "odom_reliable": False, "world_frame": "world", "body_frame": "base_link",
    "integrator": rp.INTEGRATORS[0]}


def declare(node: Node) -> DriverConfig:
    """Declare the parameters and check them; ValueError naming the bad one (the odometry
    schedule's: plant_parameters.sampling, a ConfigError)."""
    v = {name: node.declare_parameter(name, default).value for name, default in _DEFAULTS.items()}
    if v["vehicle"] not in rp.VEHICLES:
        raise ValueError(f"parameter 'vehicle' must be one of {sorted(rp.VEHICLES)}, got {v['vehicle']!r}")
    if v["mode"] not in MODES:
        raise ValueError(f"parameter 'mode' must be one of {list(MODES)}, got {v['mode']!r}")
    floats = {k: float(v[k]) for k in ("dt", "sim_dt", "mass_scale", "command_timeout", "initial_yaw")}
    for k in ("dt", "sim_dt", "mass_scale", "command_timeout"):
        if not (math.isfinite(floats[k]) and floats[k] > 0):
            raise ValueError(f"parameter '{k}' must be finite and > 0, got {v[k]!r}")
    vectors = {}
    for k in ("initial_position", "wind", "wind_force"):
        a = np.asarray(v[k], dtype=float)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"parameter '{k}' must be 3 finite numbers, got {v[k]!r}")
        vectors[k] = (float(a[0]), float(a[1]), float(a[2]))
    lockstep = LockstepConfig(int(round(floats["dt"] * 1e9)), floats["command_timeout"],
                              int(v["max_retries"]), int(v["max_steps"]), int(v["min_subscribers"]))
    cfg = DriverConfig(str(v["vehicle"]), str(v["mode"]), floats["dt"], floats["sim_dt"],
                       vectors["initial_position"], floats["initial_yaw"], vectors["wind"],
                       vectors["wind_force"], floats["mass_scale"], bool(v["aero"]), lockstep,
                       bool(v["publish_clock"]), bool(v["odom_reliable"]), str(v["world_frame"]),
                       str(v["body_frame"]), str(v["integrator"]),
                       sampling(NodeParameters(node), str(v["mode"])))
    rp.integrator_options(cfg.integrator)  # checked now (ConfigError, a ValueError)
    _ = cfg.substeps  # checked now
    return cfg


class RotorPyDriver(Node):
    """The RotorPy vehicle as a node; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.cfg = declare(self)
        params = rp.with_mass_scale(rp.vehicle_params(self.cfg.vehicle), self.cfg.mass_scale)
        wind = rp.constant_wind(self.cfg.wind) if any(self.cfg.wind) else None
        self.plant = rp.RotorPyPlant(params, self.cfg.sim_dt, wind, self.cfg.aero,
                                     rp.integrator_options(self.cfg.integrator), self.cfg.wind_force)
        self.hover = (float(params["mass"]) * rp.ROTORPY_G, np.zeros(3))
        self.lockstep = Lockstep(self.cfg.lockstep)
        self.rejected_commands, self._diverged_logged, self._ticks = 0, False, 0
        self._odom = Odometry()
        self._odom.header.frame_id, self._odom.child_frame_id = self.cfg.world_frame, self.cfg.body_frame
        self._odom_pub = self.create_publisher(Odometry, names.ODOM, odom_qos(self.cfg.odom_reliable))
        lockstep = self.cfg.mode == "lockstep"
        clock = lockstep and self.cfg.publish_clock
        self._clock_pub = self.create_publisher(Clock, names.CLOCK, 10) if clock else None
        self._cmd_sub = self.create_subscription(WrenchStamped, names.WRENCH, self._on_wrench, COMMAND_QOS)
        self.create_service(Trigger, names.RESET, self._on_reset)
        steady = RclClock(clock_type=ClockType.STEADY_TIME)
        self._samples: SampleClock | None = None
        # published samples held back by odom_latency: (RotorPy's odometry, stamp)
        self._late: DelayLine[tuple[tuple[np.ndarray, ...], Time]] = DelayLine.of(self.cfg.sampling)
        if lockstep:
            self.create_timer(min(0.05, self.cfg.lockstep.command_timeout / 2.0), self._tick, clock=steady)
        elif self.cfg.sampling is None:
            self.create_timer(self.cfg.sim_dt, self._realtime_tick, clock=steady)
        else:  # re-armed per sample by _arm_sample
            self._sample_timer = self.create_timer(self.cfg.sampling.period, self._sample_tick, clock=steady)
        s = self.cfg.sampling
        self.get_logger().info(
            f"RotorPy {self.cfg.vehicle} (mass x {self.cfg.mass_scale}, wind {list(self.cfg.wind)} m/s, "
            f"wind force {list(self.cfg.wind_force)} N, aero {self.cfg.aero}), {self.cfg.mode}, dt "
            f"{self.cfg.dt} s, sim_dt {self.cfg.sim_dt} s ({self.cfg.integrator}), start "
            f"{list(self.cfg.initial_position)}" + ("" if s is None else describe_sampling(s)))
        self._start_episode()

    # -- episode ---------------------------------------------------------------------------
    def _start_episode(self) -> None:
        self.plant.reset(self.cfg.initial_position, self.cfg.initial_yaw)
        self._command = self.hover
        self._hold = CommandHold(self.hover, self.cfg.lockstep.command_timeout)
        self._diverged_logged, self._ticks = False, 0
        self.lockstep.reset()
        if self.cfg.mode == "lockstep":
            self._offer()
            return
        now = self.get_clock().now()
        if self.cfg.sampling is None:
            self._publish(now.to_msg())
            return
        self._late.clear()  # the old episode's held samples are never sent
        self._send_sample(now)  # sample 0 of a new schedule
        self._samples = SampleClock(self.cfg.sampling, now.nanoseconds)
        self._arm_sample(self._samples, now.nanoseconds)

    def _graph(self) -> tuple[int, int]:
        return self._cmd_sub.get_publisher_count(), self._odom_pub.get_subscription_count()

    def _publish(self, stamp: Time, odometry: tuple[np.ndarray, ...] | None = None) -> None:
        """``odometry`` (position, quaternion, body velocity, body rate; default RotorPy's
        now) stamped ``stamp``, and the lockstep clock."""
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=stamp))
        pos, quat, v_body, w_body = self.plant.odometry() if odometry is None else odometry
        msg = self._odom
        msg.header.stamp = stamp
        p, o, lin, ang = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear, \
            msg.twist.twist.angular
        p.x, p.y, p.z = (float(a) for a in pos)
        o.x, o.y, o.z, o.w = (float(a) for a in quat)
        lin.x, lin.y, lin.z = (float(a) for a in v_body)
        ang.x, ang.y, ang.z = (float(a) for a in w_body)
        self._odom_pub.publish(msg)

    def _integrate(self, steps: int) -> None:
        thrust, moment = self._command
        for _ in range(steps):
            self.plant.step_ctbm(thrust, moment)
        self._check_finite()

    def _check_finite(self) -> None:
        """Log once (per episode) that RotorPy's state became non-finite."""
        if not self.plant.finite() and not self._diverged_logged:
            self.get_logger().error("RotorPy state became non-finite (diverging controller?); call reset")
            self._diverged_logged = True

    # -- lockstep --------------------------------------------------------------------------
    def _offer(self) -> None:
        ls = self.lockstep
        if ls.offer(time.monotonic(), self._graph()):
            self._publish(ns_to_stamp(ls.stamp_ns))
            if ls.phase is Phase.PAUSED and ls.k > 0:
                self.get_logger().info(f"reached max_steps = {ls.config.max_steps}; paused until reset")

    def _advance(self) -> None:
        self._integrate(self.cfg.substeps)
        self.lockstep.stepped()
        self._offer()

    def _tick(self) -> None:
        ls = self.lockstep
        action = ls.tick(time.monotonic(), self._graph())
        if action is Action.RESET:
            self._start_episode()
            return
        text = ls.explain(action, [self._command[0], *self._command[1].tolist()])
        if text:
            self.get_logger().warn(text, throttle_duration_sec=1.0)
        if action is Action.TIME_OUT:
            self._advance()
        elif action is not Action.NONE:
            self._offer()

    # -- commands --------------------------------------------------------------------------
    def _on_wrench(self, msg: WrenchStamped) -> None:
        w = msg.wrench
        thrust, moment = float(w.force.z), np.array([w.torque.x, w.torque.y, w.torque.z], dtype=float)
        if not (math.isfinite(thrust) and np.all(np.isfinite(moment))):
            self.rejected_commands += 1
            self.get_logger().warn(f"rejected a non-finite wrench ({self.rejected_commands} so far)",
                                   throttle_duration_sec=1.0)
            return
        if self.cfg.mode == "realtime":
            samples = self._samples
            now_ns = self.get_clock().now().nanoseconds
            # causal: the command in force up to now first; a span under sim_dt / 2 (RotorPy's
            # time resolution here: each advance costs a step) is flown on the new command
            if samples is not None and samples.elapsed(now_ns) >= 0.5 * self.cfg.sim_dt:
                self._fly_to(samples, now_ns)
            self._hold.update((thrust, moment), time.monotonic())
            return
        verdict = self.lockstep.command(stamp_to_ns(msg.header.stamp))
        if verdict is Verdict.STEP:
            self._command = (thrust, moment)
            self._advance()
        elif verdict is Verdict.RESET:  # the old episode's last awaited answer: dropped
            self._start_episode()

    def _realtime_tick(self) -> None:
        command, became_stale = self._hold.current(time.monotonic())
        if became_stale:
            self.get_logger().warn("no valid command within command_timeout: hover thrust, zero moments")
        self._command = command
        self._integrate(1)
        self._ticks += 1
        if self._ticks % self.cfg.substeps == 0:
            self._publish(self.get_clock().now().to_msg())

    def _arm_sample(self, samples: SampleClock, now_ns: int) -> None:
        """The timer fires at the next sample's schedule time (:meth:`SampleClock.arm`)."""
        self._sample_timer.timer_period_ns = samples.arm(now_ns)
        self._sample_timer.reset()  # next call: now + the new period

    def _fly_to(self, samples: SampleClock, now_ns: int) -> None:
        """Integrate RotorPy from the last sample or command arrival to ``now_ns`` with the
        command in force (SampleClock.take; nothing for a clock that stepped back)."""
        command, became_stale = self._hold.current(time.monotonic())
        if became_stale:
            self.get_logger().warn("no valid command within command_timeout: hover thrust, zero moments")
        self._command = command
        interval = samples.take(now_ns)
        if interval > 0.0:
            self.plant.advance(command[0], command[1], interval)
            self._check_finite()

    def _sample_tick(self) -> None:
        """A sample of the odometry schedule: integrate up to now with the command in force
        (:meth:`_fly_to`), publish it unless the schedule loses it, arm the next one."""
        samples = self._samples
        if samples is None:
            return
        now = self.get_clock().now()
        self._fly_to(samples, now.nanoseconds)
        self._send_sample(now, samples.published)
        # armed from the clock after the work: RotorPy takes milliseconds per sample, which the
        # timer's reset (from now) would otherwise add to every interval
        self._arm_sample(samples, self.get_clock().now().nanoseconds)

    def _send_sample(self, now: Any, published: bool = True) -> None:
        """The sample taken at ``now`` (an rclpy Time; ``published`` False: lost), held back by
        ``odom_latency`` (at once without one; plant_node's rule): sends those due."""
        taken = (tuple(a.copy() for a in self.plant.odometry()), now.to_msg()) if published else None
        for odometry, stamp in self._late.push(taken, now.nanoseconds):
            self._publish(stamp, odometry)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self.cfg.mode != "lockstep" or self.lockstep.request_reset(time.monotonic(), self._graph()):
            self._start_episode()
        response.success = True
        response.message = (f"reset: step 0, position {list(self.cfg.initial_position)}, "
                            f"yaw {self.cfg.initial_yaw}")
        return response


def mpc_parameter_file(vehicle: str, dt: float, horizon: int) -> str:
    """An mpc_node parameter file (YAML) with the model of ``vehicle``: the project's vehicle
    file of that name (config/vehicles/, the one source of the MPC's numbers; RotorPy keeps its
    own data of the vehicle), with ``dt`` and ``horizon``."""
    qp = dataclasses.replace(resolve_vehicle(vehicle).params(), dt=dt, horizon=horizon)
    doc = {parameter_key(): {"ros__parameters": rp.mpc_node_parameters(qp)}}
    return (f"# mpc_node model of the {vehicle} (config/vehicles/{vehicle}.yaml)\n"
            + yaml.safe_dump(doc, default_flow_style=None, sort_keys=False))


def main(argv: list[str] | None = None) -> int:
    """Run the driver until SIGINT / SIGTERM (exit 0); 1 on a bad parameter or missing RotorPy."""
    argv = sys.argv if argv is None else argv
    plain = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    opts = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    opts.add_argument("--mpc-params", choices=sorted(rp.VEHICLES), help="print an mpc_node parameter file")
    opts.add_argument("--dt", type=float, default=0.1, help="with --mpc-params: the MPC's T (s)")
    opts.add_argument("--horizon", type=int, default=30, help="with --mpc-params: the MPC's N")
    args = opts.parse_args(plain)
    if args.mpc_params:
        sys.stdout.write(mpc_parameter_file(args.mpc_params, args.dt, args.horizon))
        return 0
    # nodes.process: SIGINT / SIGTERM end the loop between callbacks, never inside one (with
    # rclpy's own handlers the context could shut down under a running wrench callback)
    return run_node(NodeProgram(RotorPyDriver, NODE_NAME, startup_errors=(ValueError, ImportError),
                                executor="single"), argv)


if __name__ == "__main__":
    sys.exit(main())
