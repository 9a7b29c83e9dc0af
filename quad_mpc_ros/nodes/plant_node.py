"""``quad_plant`` (executable ``plant_node``): the nonlinear quadcopter plant as a managed node.

Topics and services (relative, so a namespace moves a whole vehicle): publishes ``odom``
(nav_msgs/Odometry, REP-147: pose of ``body_frame`` in ``world_frame``, twist in the body
frame; reliable, keep-last 100: it matches reliable subscribers such as a tuner or recorder,
which must not lose a lockstep step, and best-effort ones such as the MPC) and, in lockstep,
``clock`` (rosgraph_msgs/Clock; relative: ``/clock`` in the root namespace, ``/<ns>/clock`` in
a namespace, where the vehicle's other nodes get ``-r /clock:=/<ns>/clock``); subscribes
``cmd/wrench`` (WrenchStamped, body frame: ``force.z = U1``, ``torque.x = l U2``, ``torque.y =
l U3``, ``torque.z = U4``; keep-last 10); offers ``reset`` (std_srvs/Trigger: hover at
``initial_position`` / ``initial_yaw``, hover-thrust command, step 0, sim time 0). Publishes
``/diagnostics`` at ~1 Hz. QoS overrides are enabled on every topic (config/qos_overrides.yaml).

Lifecycle: configure checks the parameters; activate starts step 0 (realtime: the timer
integrates); deactivate stops stepping. ``autostart`` (true) configures and activates at start
(invalid parameters: one error line, exit code 1). With ``autostart`` false the plant waits:
either a lifecycle manager activates it, or the first ``reset`` call configures and activates
it and starts the first episode (e.g. once every other node is connected).

``lockstep`` mode (default; protocol in core.lockstep): the plant is the time source. Step k
has stamp k*dt; the plant publishes ``clock`` and ``odom`` for step k, waits for the command
stamped k*dt (others are ignored), integrates (zero-order hold, RK4 with ``substeps``) and
publishes step k+1. Without a controller it re-offers step k every ``command_timeout`` s and on
graph changes; with one, a missing command is retried ``max_retries`` times, then the last valid
command is held. ``max_steps`` > 0 pauses after publishing that step; ``min_subscribers`` holds
each step until ``odom`` has that many matched subscribers. ``realtime``: a steady timer at 1/dt
integrates the latest valid command (older than ``command_timeout``: hover thrust, zero torques)
and stamps with the node clock. Non-finite wrenches are rejected (logged, counted).

Parameters: ``mode`` (lockstep|realtime), ``dt`` (s), ``substeps`` (4), ``initial_position``
(m, paper start) and ``initial_yaw`` (rad) (live, used on reset), ``command_timeout`` (0.5 s),
``max_retries`` (2), ``max_steps`` (0), ``autostart`` (true), ``min_subscribers`` (0),
``publish_clock`` (true), ``world_frame`` (world), ``body_frame`` (base_link), ``hardware_id``
('' = namespace), ``vehicle.*`` (QBall 2 table).
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from .. import names
from ..core.dynamics import step as plant_step
from ..core.episode import PAPER_START, hover_state
from ..core.lockstep import Action, Lockstep, LockstepConfig, Phase
from . import common
from .common import COMMAND_QOS, MONITOR_QOS, ODOM_PUB_QOS

NODE_NAME = names.PLANT_NODE
MODES = ("lockstep", "realtime")


class PlantNode(LifecycleNode):
    """Nonlinear plant simulator; see the module docstring for topics, modes and parameters."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._active, self._configured, self._declare_error, self.autostart = False, False, "", True
        self.rejected_commands = 0
        try:
            self._declare()
        except common.CONFIG_ERRORS as exc:  # reported by configure (and exit 1 with autostart)
            self._declare_error = str(exc)
            if self.autostart:
                raise
            return
        self._create_entities()
        if self.autostart:
            self.trigger_configure()
            self.trigger_activate()
        else:
            self.get_logger().info("autostart is false: waiting for activation or a reset call")

    def _declare(self) -> None:
        d = common.declare
        self.autostart = bool(d(self, "autostart", True, "configure and activate at start (else on reset)"))
        self.params = common.vehicle_parameters(self, limits=False)
        self.mode = common.as_choice(d(self, "mode", "lockstep", "lockstep | realtime"), "mode", MODES)
        self.substeps = common.as_int(d(self, "substeps", 4, "RK4 sub-steps per dt"), "substeps", 1)
        self._initial_position = common.as_float_list(
            d(self, "initial_position", [float(v) for v in PAPER_START], "hover position at start and "
              "on reset (m)", read_only=False), "initial_position", (3,))
        self._initial_yaw = common.as_float(
            d(self, "initial_yaw", 0.0, "heading at start and on reset (rad)", read_only=False), "initial_yaw")
        self.command_timeout = common.as_float(
            d(self, "command_timeout", 0.5, "wall-clock s to wait for a command"), "command_timeout", positive=True)
        self.lockstep = Lockstep(LockstepConfig(
            dt_ns=common.seconds_to_ns(self.params.dt), command_timeout=self.command_timeout,
            max_retries=common.as_int(d(self, "max_retries", 2, "lockstep: re-publish a step this often "
                                        "before holding"), "max_retries", 0),
            max_steps=common.as_int(d(self, "max_steps", 0, "lockstep: pause after this many steps (0 = "
                                      "never)"), "max_steps", 0),
            min_subscribers=common.as_int(d(self, "min_subscribers", 0, "lockstep: hold a step until odom "
                                            "has this many subscribers"), "min_subscribers", 0)))
        self.publish_clock = bool(d(self, "publish_clock", True, "lockstep: publish clock"))
        self.world_frame = str(d(self, "world_frame", "world", "odometry frame_id"))
        self.body_frame = str(d(self, "body_frame", "base_link", "odometry child_frame_id"))
        hw = str(d(self, "hardware_id", "", "diagnostics hardware_id ('' = namespace)"))
        self.hardware_id = hw or self.get_namespace().strip("/") or self.get_name()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._hover = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        self._restart_state()

    def _create_entities(self) -> None:
        o = common.qos_overrides()
        self._odom_pub = self.create_publisher(Odometry, names.ODOM, ODOM_PUB_QOS, qos_overriding_options=o)
        self._clock_pub = (self.create_publisher(Clock, names.CLOCK, 10, qos_overriding_options=o)
                           if self.mode == "lockstep" and self.publish_clock else None)
        self._diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, MONITOR_QOS,
                                               qos_overriding_options=o)
        self._cmd_sub = self.create_subscription(WrenchStamped, names.WRENCH, self._on_wrench, COMMAND_QOS,
                                                 qos_overriding_options=o)
        self.create_service(Trigger, names.RESET, self._on_reset)
        steady = common.steady_clock()
        if self.mode == "lockstep":
            self.create_timer(min(0.05, self.command_timeout / 2.0), self._on_lockstep_timer, clock=steady)
        else:
            self.create_timer(self.params.dt, self._on_realtime_tick, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)

    # -- lifecycle ------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        if self._declare_error:
            self.get_logger().error(f"configure failed: invalid configuration: {self._declare_error}")
            return TransitionCallbackReturn.FAILURE
        self._configured = True
        self.get_logger().info(
            f"{self.mode} plant: dt {self.params.dt} s, {self.substeps} RK4 sub-steps, start "
            f"{self._initial_position.tolist()} yaw {self._initial_yaw}, command timeout {self.command_timeout} s"
            + (f", {self.lockstep.config.max_retries} retries, max_steps {self.lockstep.config.max_steps}"
               if self.mode == "lockstep" else ""))
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self._active = True
        self._start_episode()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._active = False
        self.lockstep.stop()
        self.get_logger().info(f"inactive: stepping stopped at step {self.lockstep.k}")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._active = self._configured = False
        self.lockstep.stop()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        return self.on_cleanup(state)

    # -- parameters -----------------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate run-time changes of initial_position / initial_yaw (used by ``reset``)."""
        updates: dict[str, Any] = {}
        try:
            for p in params:
                if p.name == "initial_position":
                    updates[p.name] = common.as_float_list(p.value, p.name, (3,))
                elif p.name == "initial_yaw":
                    updates[p.name] = common.as_float(p.value, p.name)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._initial_position = updates.get("initial_position", self._initial_position)
        self._initial_yaw = updates.get("initial_yaw", self._initial_yaw)
        return SetParametersResult(successful=True)

    # -- stepping -------------------------------------------------------------------------
    @property
    def step_index(self) -> int:
        """Current step k (its state is the latest odometry)."""
        return self.lockstep.k

    def _restart_state(self) -> None:
        self._x = hover_state(self._initial_position, self._initial_yaw)
        self._u = self._hover.copy()
        self._last_cmd_time, self._stale, self._diverged_logged = -math.inf, False, False
        self._held_logged = -1

    def _start_episode(self) -> None:
        self._restart_state()
        self.lockstep.reset()
        if self.mode == "lockstep":
            self._offer()
        else:
            self._publish(self.get_clock().now().to_msg())

    def _graph(self) -> tuple[int, int]:
        return (self._cmd_sub.get_publisher_count(), self._odom_pub.get_subscription_count())

    def _publish(self, stamp) -> None:
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=stamp))
        self._odom_pub.publish(common.state_to_odometry(self._x, stamp, self.world_frame, self.body_frame))

    def _offer(self) -> None:
        """Lockstep: publish step k, or hold it for subscribers (logged once per step)."""
        ls = self.lockstep
        if ls.offer(time.monotonic(), self._graph()):
            self._publish(common.ns_to_stamp(ls.stamp_ns))
            if ls.phase is Phase.PAUSED and ls.k > 0:
                self.get_logger().info(f"reached max_steps = {ls.config.max_steps}; paused until reset")
        elif ls.phase is Phase.HELD and self._held_logged != ls.k:
            self._held_logged = ls.k
            self.get_logger().info(f"holding step {ls.k} until odom has {ls.config.min_subscribers} subscribers")

    def _integrate(self, u: np.ndarray) -> None:
        self._x = plant_step(self._x, u, self.params, self.params.dt, self.substeps)
        if not np.all(np.isfinite(self._x)) and not self._diverged_logged:
            self.get_logger().error("state became non-finite (diverging controller?); call reset")
            self._diverged_logged = True

    def _advance(self) -> None:
        """Lockstep: integrate step k with the held command, offer step k+1."""
        self._integrate(self._u)
        self.lockstep.stepped()
        self._offer()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        u = common.wrench_to_u(msg, self.params.l)
        if not np.all(np.isfinite(u)):
            self.rejected_commands += 1
            self.get_logger().warn(f"rejected a non-finite wrench command ({self.rejected_commands} so far); "
                                   "holding the last valid command", throttle_duration_sec=1.0)
            return
        if self.mode == "realtime":
            self._u, self._last_cmd_time = u, time.monotonic()
        elif self.lockstep.accepts(common.stamp_to_ns(msg.header.stamp)):
            self._u = u
            self._advance()

    def _on_lockstep_timer(self) -> None:
        ls = self.lockstep
        action = ls.tick(time.monotonic(), self._graph())
        if action is Action.NO_CONTROLLER:
            self.get_logger().info("waiting for a controller publishing on cmd/wrench", throttle_duration_sec=5.0)
        elif action is Action.RETRY:
            self.get_logger().warn(f"no command for step {ls.k} within {self.command_timeout} s; re-publishing "
                                   f"(retry {ls.retries}/{ls.config.max_retries})", throttle_duration_sec=1.0)
        elif action is Action.TIME_OUT:
            self.get_logger().warn(
                f"no command for step {ls.k} after {ls.config.max_retries} retries; holding the last command "
                f"{self._u.tolist()} ({ls.timeouts} time-outs so far)", throttle_duration_sec=1.0)
            self._advance()
            return
        if action is not Action.NONE:
            self._offer()

    def _on_realtime_tick(self) -> None:
        if not self._active:
            return
        stale = time.monotonic() - self._last_cmd_time > self.command_timeout
        if stale and not self._stale:
            self.get_logger().warn(f"no valid command for {self.command_timeout} s: applying hover thrust, "
                                   "zero torques")
        self._stale = stale
        self._integrate(self._hover if stale else self._u)
        self._publish(self.get_clock().now().to_msg())

    def _publish_diagnostics(self) -> None:
        ls = self.lockstep
        level = DiagnosticStatus.WARN if ls.timeouts or self.rejected_commands or self._stale else DiagnosticStatus.OK
        values = {"active": self._active, "mode": self.mode, "step": ls.k, "phase": ls.phase.value,
                  "timeouts": ls.timeouts, "rejected_commands": self.rejected_commands}
        arr = DiagnosticArray()
        arr.header.stamp = (common.ns_to_stamp(ls.stamp_ns) if self.mode == "lockstep"
                            else self.get_clock().now().to_msg())
        arr.status = [common.diagnostic_status(f"{self.get_name()}: simulator", level,
                                               "active" if self._active else "inactive", values, self.hardware_id)]
        self._diag_pub.publish(arr)

    # -- reset ----------------------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if not self._active:  # the first reset brings a waiting plant up (autostart false)
            if not self._configured and self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                response.success, response.message = False, f"cannot configure: {self._declare_error}"
                return response
            self.trigger_activate()  # starts the episode
        else:
            self._start_episode()
        response.success = True
        response.message = (f"reset: step 0, position {self._initial_position.tolist()}, yaw {self._initial_yaw}"
                            + (", sim time 0" if self.mode == "lockstep" else ""))
        self.get_logger().info(response.message, throttle_duration_sec=5.0)
        return response


def main(args: list[str] | None = None) -> int:
    """Run the plant until SIGINT / SIGTERM; exit code 1 on invalid parameters."""
    if common.print_help_if_requested(args, __doc__, "plant_node"):
        return 0
    return common.run_node(PlantNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
