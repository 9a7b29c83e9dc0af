# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``quad_plant`` (executable ``plant_node``): the nonlinear quadcopter plant as a managed node.

Topics (relative, so a namespace moves a vehicle; QoS overrides enabled, see
config/qos_overrides.yaml): publishes ``odom`` (Odometry, REP-147, ``body_frame`` in
``world_frame``; reliable keep-last 100: matches reliable readers such as a tuner or recorder,
which must not lose a lockstep step, and best-effort ones such as the MPC), in lockstep ``clock``
(rosgraph_msgs/Clock on the relative topic: ``/clock`` in the root namespace, ``/<ns>/clock`` in
a namespace, whose nodes get ``-r /clock:=/<ns>/clock``) and ``/diagnostics`` (~1 Hz);
subscribes ``cmd/wrench`` (body frame: ``force.z = U1``, ``torque = (l U2, l U3, U4)``;
keep-last 10). Service ``reset`` (Trigger): hover at ``initial_position``/``initial_yaw``, hover
command, step 0 and sim time 0; in lockstep a reset while the controller's answer to the current
step is on its way happens once that answer arrived (dropped; at most ``command_timeout``), so it
is never taken for the new step 0's answer.

Lifecycle (rclpy idiom, nodes.lifecycle): configure checks parameters and creates the topics and
timers (the ``reset`` service exists from the start); activate starts step 0; deactivate stops
stepping (the lifecycle publishers fall silent); cleanup removes the topics. ``autostart``
(true) configures and activates at start (invalid parameters: one error line, exit code 1).
With ``autostart`` false the plant waits, unconfigured, for a lifecycle manager or the first
``reset``, which configures, activates and starts the first episode.

``lockstep`` (default; protocol in core.lockstep): step k is stamped k*dt; the plant publishes
it, waits for the command with that stamp (others ignored), integrates (RK4, ``substeps``) and
publishes k+1. Without a controller step k is re-offered; with one, a missing command is
retried ``max_retries`` times, then the last valid command is held. ``max_steps`` > 0 pauses
after that step; ``min_subscribers`` holds each step until ``odom`` has that many subscribers.
``realtime``: a steady timer integrates the latest valid command (older than ``command_timeout``:
hover thrust, zero torques), node-clock stamps. Non-finite wrenches are rejected and counted.
With ``odom_rate`` 0 (default) the timer ticks every ``dt`` and each tick integrates one ``dt``.
With ``odom_rate`` > 0 the samples follow a core.model.sampling schedule (``odom_jitter``,
``odom_dropout``, ``odom_outage`` at ``odom_outage_at`` s, ``odom_seed``, ``odom_latency``: a
published sample held back that long, in whole samples, stamped with its sample time, unlike
a sensor model's delay, whose stale state carries the current stamp; docs/maths.md §11.4): each
tick integrates the *measured* node-clock interval since the previous sample (``Plant.advance``,
sub-steps no longer than dt / ``substeps``) with the commands in force over it, each from its
arrival (the plant is integrated up to an arriving command with the one before), and stamps
the sample with its node-clock time, so a late tick is a longer interval, never a wrong stamp;
a lost sample is integrated but not published. **Choice:** the timer is re-armed per sample (period set to the
time left to the next sample's schedule time, then reset from the tick), not a fast base timer
polled for the next sample time: one wake-up per sample; the executor's latency moves a sample
a little late (the measured intervals absorb it: that one longer, the next shorter) without
slowing the stream. Reset or activation restarts the schedule. A sensor model's delay then
counts samples, not steps of dt.

Parameters (declared in plant_parameters, shown with defaults in config/plant.yaml):
``mode``, ``dt``, ``substeps``, live ``initial_position``/``initial_yaw``, ``command_timeout``,
``max_retries``, ``max_steps``, ``autostart``, ``min_subscribers``, ``publish_clock``, ``odom_*``,
``wind_force``
(constant world-frame force, N, added to ``plant.wind_force``), ``world_frame`` (world), ``body_frame``,
``hardware_id``, ``vehicle.*``, ``limits.*`` and the plant fidelity of a vehicle file (core.model.vehicle:
``rotor.*``, ``motor.*``, ``envelope.*``, ``plant.*``, ``sensor.*``; unset: the paper's plant), so one
vehicle file (``--params-file config/vehicles/crazyflie.yaml``, its ``/**:`` section) configures the
plant and ``mpc_node``. With a sensor model the odometry is the delayed, noisy observation.
``/diagnostics`` also gives ``last_callback_age_s``: wall s since the node's last callback.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from .. import names
from ..core.control.lockstep import CommandHold, Lockstep
from ..core.experiments.episode import hover_state
from ..core.model.dynamics import Plant
from ..core.model.sampling import DelayLine, SampleClock
from . import conversions, plant_lockstep, plant_parameters
from .diagnostics import Liveness
from .lifecycle import ManagedEntities, publish_live
from .parameters import NodeParameters
from .plant_lockstep import LockstepDriver
from .process import STARTUP_ERRORS, NodeProgram, ProcessHooks, run_main
from .qos import CLOCK_QOS, COMMAND_QOS, MONITOR_QOS, ODOM_PUB_QOS

NODE_NAME = names.PLANT_NODE
SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class PlantNode(ProcessHooks, LifecycleNode):
    """Nonlinear plant simulator; see the module docstring for topics, modes and parameters."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.parameters = NodeParameters(self)
        self.liveness = Liveness()
        self._entities = ManagedEntities(self, self.liveness)
        self._declare_error, self.autostart, self.rejected_commands = "", True, 0
        try:
            self.autostart = bool(self.parameters.declare("autostart", True,
                                                          "configure and activate at start"))
            self.cfg = plant_parameters.declare(self.parameters)
            self._initial_position, self._initial_yaw = plant_parameters.initial_pose(self.parameters)
        except STARTUP_ERRORS as exc:  # reported by configure (and exit 1 with autostart)
            self._declare_error = str(exc)
            if self.autostart:
                raise
            return
        self.params, self.mode = self.cfg.vehicle, self.cfg.mode
        self.add_on_set_parameters_callback(self.liveness.wrap(self._on_set_parameters))
        self.create_service(Trigger, names.RESET, self.liveness.wrap(self._on_reset))
        if not self.autostart:
            self.get_logger().info("autostart is false: waiting for a lifecycle manager or a reset call")
        elif self.trigger_configure() == SUCCESS:
            self.trigger_activate()

    # -- lifecycle ------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._declare_error:
            self.get_logger().error(f"configure failed: invalid configuration: {self._declare_error}")
            return FAILURE
        self._create_entities()
        self.get_logger().info(plant_parameters.describe(self.cfg, self._initial_position, self._initial_yaw))
        return super().on_configure(state)

    def _create_entities(self) -> None:
        """The plant, the lockstep driver, the topics and the timers of one configuration."""
        self.command_timeout = self.cfg.command_timeout
        self.lockstep = Lockstep(self.cfg.lockstep)
        self._stepper = LockstepDriver(self.lockstep, self._graph, self._publish, self._integrate,
                                       self._start_episode, self.get_logger())
        self._hover = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        # the state as 12 floats between steps; one reused Odometry and Clock per step
        self._plant = Plant(self.params, self.params.dt, self.cfg.substeps, options=self.cfg.options)
        self._observed = self.cfg.options.sensor.active  # odometry: the sensor's view, not the truth
        self._wind = tuple(self.cfg.wind_force) if any(self.cfg.wind_force) else None
        self._odom = conversions.OdometryWriter(self.cfg.world_frame, self.cfg.body_frame)
        self._clock_msg = Clock()
        self._restart_state()
        e = self._entities
        self._odom_pub = e.lifecycle_publisher(Odometry, names.ODOM, ODOM_PUB_QOS)
        lockstep_clock = self.mode == "lockstep" and self.cfg.publish_clock
        self._clock_pub = e.lifecycle_publisher(Clock, names.CLOCK, CLOCK_QOS) if lockstep_clock else None
        self._diag_pub = e.publisher(DiagnosticArray, names.DIAGNOSTICS, MONITOR_QOS)  # also inactive
        self._cmd_sub = e.subscription(WrenchStamped, names.WRENCH, self._on_wrench, COMMAND_QOS)
        self._samples: SampleClock | None = None  # the odometry schedule's, from activation
        # published samples held back by odom_latency: (state floats, stamp)
        self._late: DelayLine[tuple[list[float], Any]] = DelayLine.of(self.cfg.sampling)
        if self.mode == "lockstep":
            e.timer(min(0.05, self.command_timeout / 2.0), self._stepper.tick)
        elif self.cfg.sampling is None:
            e.timer(self.params.dt, self._on_realtime_tick)
        else:  # re-armed per sample by _arm_sample
            self._sample_timer = e.timer(self.cfg.sampling.period, self._on_sample_tick)
        e.timer(1.0, self._publish_diagnostics, live=False)  # it reports the liveness

    def _is_configured(self) -> bool:
        """Entities exist: configured (inactive or active)."""
        return len(self._entities) > 0

    def _is_active(self) -> bool:
        """The lifecycle state is active (read from the odometry's lifecycle publisher)."""
        return self._is_configured() and self._odom_pub.is_activated

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = super().on_activate(state)  # enables the lifecycle publishers first
        self._start_episode()  # step 0 (lockstep), or the realtime timer integrates
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.lockstep.stop()
        self.get_logger().info(f"inactive: stepping stopped at step {self.lockstep.k}")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:  # also shutdown
        if self._is_configured():
            self.lockstep.stop()
        self._entities.destroy()
        return SUCCESS

    on_shutdown = on_cleanup

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate run-time changes of initial_position / initial_yaw (used by ``reset``)."""
        new = {p.name: p.value for p in params if p.name in ("initial_position", "initial_yaw")}
        try:
            self._initial_position, self._initial_yaw = plant_parameters.initial_pose(self.parameters, new)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # -- stepping -------------------------------------------------------------------------
    def _restart_state(self) -> None:
        self._plant.reset(hover_state(self._initial_position, self._initial_yaw))
        self._stepper.restart(self._hover.copy())
        self._hold = CommandHold(self._hover, self.command_timeout)
        self._diverged_logged = False

    def _request_episode(self) -> None:
        """Reset now, or once the answers in flight to the current lockstep step arrived
        (core.control.lockstep RESETTING: they must not be taken for the new step 0's answer)."""
        if self.mode != "lockstep" or self._stepper.request_reset():
            self._start_episode()

    def _start_episode(self) -> None:
        self._restart_state()
        self.lockstep.reset()
        if self.mode == "lockstep":
            self._stepper.offer()
            return
        now = self.get_clock().now()
        if self.cfg.sampling is None:
            self._publish(now.to_msg())
            return
        self._late.clear()  # the old episode's held samples are never sent
        self._send_sample(now)  # sample 0 of a new schedule
        self._samples = samples = SampleClock(self.cfg.sampling, now.nanoseconds)
        self._arm_sample(samples, now.nanoseconds)

    def _graph(self) -> tuple[int, int]:  # (controllers, odometry readers)
        return (self._cmd_sub.get_publisher_count(), self._odom_pub.get_subscription_count())

    def _publish(self, stamp: Any, state: list[float] | None = None) -> None:
        """Odometry of ``state`` (12 floats; default: the plant's now, as the sensor sees it)
        stamped ``stamp``, and the lockstep clock."""
        if self._clock_pub is not None:
            self._clock_msg.clock = stamp
            self._clock_pub.publish(self._clock_msg)
        s = self._observed_state() if state is None else state
        publish_live(self, self._odom_pub, self._odom.fill(s, stamp))

    def _observed_state(self) -> list[float]:
        return self._plant.observe().tolist() if self._observed else list(self._plant.floats)

    def _send_sample(self, now: Any, published: bool = True) -> None:
        """The schedule's sample taken at ``now`` (an rclpy Time; ``published`` False: lost),
        held back by ``odom_latency`` (DelayLine; at once without one): sends those due."""
        taken = (self._observed_state(), now.to_msg()) if published else None
        for state, stamp in self._late.push(taken, now.nanoseconds):
            self._publish(stamp, state)

    @property
    def state(self) -> np.ndarray:
        """(12,) current plant state (a new array)."""
        return self._plant.state

    def _integrate(self, u: np.ndarray) -> None:
        self._check_finite(self._plant.step(u, self._wind))

    def _check_finite(self, s: list[float]) -> None:
        """Log once (per episode) that the state ``s`` (12 floats) became non-finite."""
        finite = math.isfinite(sum(s)) or all(math.isfinite(v) for v in s)  # scalar check
        if not finite and not self._diverged_logged:
            self.get_logger().error("state became non-finite (diverging controller?); call reset")
            self._diverged_logged = True

    def _on_wrench(self, msg: WrenchStamped) -> None:
        u = conversions.wrench_to_u(msg, self.params.l)
        if not np.all(np.isfinite(u)):
            self.rejected_commands += 1
            self.get_logger().warn(f"rejected a non-finite wrench command ({self.rejected_commands} so far); "
                                   "holding the last valid command", throttle_duration_sec=1.0)
            return
        if self.mode == "realtime":
            if self._samples is not None and self._is_active():  # causal: the old one up to now
                self._fly_to(self._samples, self.get_clock().now().nanoseconds)
            self._hold.update(u, time.monotonic())
            return
        self._stepper.command(u, conversions.stamp_to_ns(msg.header.stamp))

    def _held_command(self) -> np.ndarray:
        """Realtime: the latest valid command (4,), or hover once it is older than
        ``command_timeout`` (logged when that happens)."""
        u, became_stale = self._hold.current(time.monotonic())
        if became_stale:
            self.get_logger().warn(
                f"no valid command for {self.command_timeout} s: applying hover thrust, zero torques")
        return u

    def _on_realtime_tick(self) -> None:
        if not self._is_active():
            return
        u = self._held_command()
        self._integrate(u)
        self._publish(self.get_clock().now().to_msg())

    def _arm_sample(self, samples: SampleClock, now_ns: int) -> None:
        """The timer fires at the next sample's schedule time (from the episode start:
        :meth:`SampleClock.arm`), so the executor's latency does not slow the stream down."""
        self._sample_timer.timer_period_ns = samples.arm(now_ns)
        self._sample_timer.reset()  # next call: now + the new period

    def _fly_to(self, samples: SampleClock, now_ns: int) -> None:
        """Integrate from the last sample or command arrival to ``now_ns`` with the command in
        force (SampleClock.take; nothing for a clock that stepped back)."""
        interval = samples.take(now_ns)
        if interval > 0.0:
            self._check_finite(self._plant.advance(self._held_command(), interval, self._wind))

    def _on_sample_tick(self) -> None:
        """A sample of the odometry schedule: integrate up to now with the command in force
        (:meth:`_fly_to`), publish it (after ``odom_latency``) unless the schedule loses it,
        arm the next one."""
        if (samples := self._samples) is None or not self._is_active():
            return
        now = self.get_clock().now()
        self._fly_to(samples, now.nanoseconds)
        self._send_sample(now, samples.published)
        self._arm_sample(samples, now.nanoseconds)

    def _publish_diagnostics(self) -> None:
        if not self._is_configured():  # an event still queued when cleanup destroyed the timer
            return
        ls = self.lockstep
        lockstep = self.mode == "lockstep"
        stamp = conversions.ns_to_stamp(ls.stamp_ns) if lockstep else self.get_clock().now().to_msg()
        self._diag_pub.publish(plant_lockstep.diagnostics(
            stamp, f"{self.get_name()}: simulator", self.cfg.hardware_id, ls, self.mode, self._is_active(),
            self.rejected_commands, self._hold.stale, self.liveness.age()))

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if not self._is_active():  # the first reset brings a waiting plant up (autostart false)
            if not self._is_configured() and self.trigger_configure() != SUCCESS:
                response.success, response.message = False, f"cannot configure: {self._declare_error}"
                return response
            self.trigger_activate()  # starts the episode
        else:
            self._request_episode()
        response.success, response.message = True, (
            f"reset: step 0, position {self._initial_position.tolist()}, yaw {self._initial_yaw}"
            + (", sim time 0" if self.mode == "lockstep" else ""))
        self.get_logger().info(response.message, throttle_duration_sec=5.0)
        return response


def main(args: list[str] | None = None) -> int:
    """Run the plant until SIGINT / SIGTERM; exit code 1 on invalid parameters."""
    return run_main(NodeProgram(PlantNode, NODE_NAME), args, __doc__, "plant_node")


if __name__ == "__main__":
    sys.exit(main())
