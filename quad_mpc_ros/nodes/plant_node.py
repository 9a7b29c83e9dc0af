"""``quad_plant`` node (executable ``plant_node``): the nonlinear quadcopter plant (core dynamics).

Topics and services (all relative, so a namespace moves a whole vehicle):

- publishes ``odom`` (nav_msgs/Odometry, REP-147: pose of ``body_frame`` in ``world_frame``,
  ENU; twist in the body frame) and, in lockstep mode, ``/clock`` (rosgraph_msgs/Clock);
- subscribes ``cmd/wrench`` (geometry_msgs/WrenchStamped, body frame: ``force.z = U1``,
  ``torque.x = l U2``, ``torque.y = l U3``, ``torque.z = U4``; ``force.x/.y`` are not actuated);
- offers ``reset`` (std_srvs/Trigger): state back to the hover at ``initial_position`` /
  ``initial_yaw`` (read from the parameters at the call), held command back to hover thrust,
  step counter k back to 0.

Modes (parameter ``mode``):

``lockstep`` (default): the plant is the time source. Step k has the stamp k*dt exactly (sim
time starts at 0 and restarts at 0 on ``reset``, like a simulator's world reset). The plant
publishes ``/clock`` = stamp_k and ``odom`` for step k, then waits for the ``cmd/wrench`` whose
header stamp equals stamp_k, integrates the dynamics over dt with that command (zero-order hold,
RK4 with ``substeps``), and publishes step k+1. Commands with any other stamp are ignored (late
answers to an earlier step, or to the episode before a reset). Missing commands: while nobody
publishes on ``cmd/wrench`` the plant does not advance (it re-publishes step k every
``command_timeout`` s and whenever the graph changes, so start-up order does not matter). Once a
controller exists, a command that does not come within ``command_timeout`` (wall-clock s) is
logged and step k is re-published (retry) up to ``max_retries`` times; then the plant integrates
with the last valid command held and moves on (DESIGN "Time"). ``max_steps`` > 0 pauses the plant
after publishing step ``max_steps`` (until ``reset``), so an episode has exactly that many steps.

``realtime``: a wall-clock (steady) timer at 1/dt integrates with the latest valid command and
publishes ``odom`` stamped with the node's clock. A command older than ``command_timeout`` s is
stale; the plant then applies the safe command hover thrust m*g with zero torques (documented
choice: it holds altitude and attitude rates instead of dropping), and logs it (throttled).

Bad commands: a wrench with a non-finite value is rejected (logged, throttled, counted) and the
last valid command stays held. A state that becomes non-finite (a diverging controller) is still
published as it is, with an error log; ``reset`` recovers.

Parameters: ``mode`` (lockstep|realtime), ``dt`` (s, default T of the vehicle table),
``substeps`` (4), ``initial_position`` (m, [x, y, z], paper start), ``initial_yaw`` (rad, 0),
``command_timeout`` (wall s, 0.5), ``max_retries`` (2), ``max_steps`` (0 = unlimited),
``autostart`` (true; false: publish nothing until the first ``reset``, which starts the first
episode, e.g. once every other node is connected), ``min_subscribers`` (lockstep: hold each
step until ``odom`` has at least this many matched subscribers, 0; e.g. a recorder that must
not miss step 0 — a subscription seen in the graph may not be matched to this publisher yet),
``publish_clock`` (true; lockstep only),
``world_frame`` (world), ``body_frame`` (base_link), ``vehicle.*`` (QBall 2 table defaults
from QuadParams). Only ``initial_position`` and ``initial_yaw`` can be changed at run time
(they take effect on ``reset``); the rest are read-only. Invalid values at start-up: one error
line and exit code 1.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from ..core.dynamics import step as plant_step
from ..core.episode import PAPER_START, hover_state
from . import common
from .common import CONTROL_QOS

NODE_NAME = "quad_plant"
MODES = ("lockstep", "realtime")


class PlantNode(Node):
    """Nonlinear plant simulator; see the module docstring for topics, modes and parameters."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = common.vehicle_parameters(self, limits=False)
        d = common.declare
        self.mode = common.as_choice(d(self, "mode", "lockstep", "lockstep | realtime"), "mode", MODES)
        self.substeps = common.as_int(d(self, "substeps", 4, "RK4 sub-steps per dt"), "substeps", 1)
        self._initial_position = common.as_float_list(
            d(self, "initial_position", [float(v) for v in PAPER_START],
              "hover position at start and on reset (m)", read_only=False),
            "initial_position", (3,),
        )
        self._initial_yaw = common.as_float(
            d(self, "initial_yaw", 0.0, "heading at start and on reset (rad)", read_only=False),
            "initial_yaw",
        )
        self.command_timeout = common.as_float(
            d(self, "command_timeout", 0.5, "wall-clock s to wait for a command"),
            "command_timeout", positive=True,
        )
        self.max_retries = common.as_int(
            d(self, "max_retries", 2, "lockstep: re-publish a step this often before holding"),
            "max_retries", 0,
        )
        self.max_steps = common.as_int(
            d(self, "max_steps", 0, "lockstep: pause after this many steps (0 = never)"),
            "max_steps", 0,
        )
        self.autostart = bool(d(self, "autostart", True, "start stepping at once (else on reset)"))
        self.min_subscribers = common.as_int(
            d(self, "min_subscribers", 0, "lockstep: hold a step until odom has this many subscribers"),
            "min_subscribers", minimum=0,
        )
        self._held = False  # lockstep: a step waits for min_subscribers
        self.publish_clock = bool(d(self, "publish_clock", True, "lockstep: publish /clock"))
        self.world_frame = str(d(self, "world_frame", "world", "odometry frame_id"))
        self.body_frame = str(d(self, "body_frame", "base_link", "odometry child_frame_id"))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._dt_ns = common.seconds_to_ns(self.params.dt)
        self._hover = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        self._x = hover_state(self._initial_position, self._initial_yaw)
        self._u = self._hover.copy()
        self._k = 0
        self._waiting = False
        self._retries = 0
        self._published_at = 0.0
        self._graph = (-1, -1)
        self._last_cmd_time = -math.inf
        self._stale = False
        self._started = True
        self._diverged_logged = False
        self.rejected_commands = 0
        self.timeouts = 0

        self._odom_pub = self.create_publisher(Odometry, "odom", CONTROL_QOS)
        self._clock_pub = (
            self.create_publisher(Clock, "/clock", 10)
            if self.mode == "lockstep" and self.publish_clock else None
        )
        self._cmd_sub = self.create_subscription(WrenchStamped, "cmd/wrench", self._on_wrench, CONTROL_QOS)
        self.create_service(Trigger, "reset", self._on_reset)
        steady = common.steady_clock()
        if self.mode == "lockstep":
            period = min(0.05, self.command_timeout / 2.0)
            self.create_timer(period, self._on_lockstep_timer, clock=steady)
        else:
            self.create_timer(self.params.dt, self._on_realtime_tick, clock=steady)
        self.get_logger().info(
            f"{self.mode} plant: dt {self.params.dt} s, {self.substeps} RK4 sub-steps, start "
            f"{self._initial_position.tolist()} yaw {self._initial_yaw}, command timeout "
            f"{self.command_timeout} s"
            + (f", {self.max_retries} retries, max_steps {self.max_steps}" if self.mode == "lockstep" else "")
        )
        if self.autostart:
            self._publish_step()
        else:
            self._started = False
            self.get_logger().info("autostart is false: waiting for a reset call to start")

    # -- parameters ---------------------------------------------------------------------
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
        if "initial_position" in updates:
            self._initial_position = updates["initial_position"]
        if "initial_yaw" in updates:
            self._initial_yaw = updates["initial_yaw"]
        return SetParametersResult(successful=True)

    # -- stepping -----------------------------------------------------------------------
    @property
    def step_index(self) -> int:
        """Current step k (its state is the latest odometry)."""
        return self._k

    @property
    def state(self) -> np.ndarray:
        """Current state (12,) (copy)."""
        return self._x.copy()

    def _stamp(self):
        if self.mode == "lockstep":
            return common.ns_to_stamp(self._k * self._dt_ns)
        return self.get_clock().now().to_msg()

    def _graph_state(self) -> tuple[int, int]:
        return (self._cmd_sub.get_publisher_count(), self._odom_pub.get_subscription_count())

    def _publish_step(self) -> None:
        """Publish /clock (lockstep) and odom for the current step; start waiting (lockstep).

        Lockstep with too few matched odom subscribers: the step is held, and the timer
        publishes it once they are there.
        """
        if self.mode == "lockstep" and self._odom_pub.get_subscription_count() < self.min_subscribers:
            if not self._held:
                self.get_logger().info(
                    f"holding step {self._k} until odom has {self.min_subscribers} subscribers")
            self._held, self._waiting = True, False
            return
        self._held = False
        stamp = self._stamp()
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=stamp))
        self._odom_pub.publish(
            common.state_to_odometry(self._x, stamp, self.world_frame, self.body_frame)
        )
        if self.mode == "lockstep":
            self._waiting = True
            self._published_at = time.monotonic()
            self._graph = self._graph_state()

    def _integrate(self, u: np.ndarray) -> None:
        self._x = plant_step(self._x, u, self.params, self.params.dt, self.substeps)
        self._k += 1
        if not np.all(np.isfinite(self._x)) and not self._diverged_logged:
            self.get_logger().error(
                f"state became non-finite at step {self._k} (diverging controller?); call reset"
            )
            self._diverged_logged = True

    def _advance(self) -> None:
        """Lockstep: integrate step k with the held command, publish step k+1 (or pause)."""
        self._waiting = False
        self._retries = 0
        self._integrate(self._u)
        self._publish_step()
        if self.max_steps and self._k >= self.max_steps:
            self._waiting = False
            self.get_logger().info(f"reached max_steps = {self.max_steps}; paused until reset")

    def _on_wrench(self, msg: WrenchStamped) -> None:
        u = common.wrench_to_u(msg, self.params.l)
        if not np.all(np.isfinite(u)):
            self.rejected_commands += 1
            self.get_logger().warn(
                f"rejected a non-finite wrench command ({self.rejected_commands} so far); "
                "holding the last valid command", throttle_duration_sec=1.0,
            )
            return
        if self.mode == "realtime":
            self._u = u
            self._last_cmd_time = time.monotonic()
            return
        if not self._waiting or common.stamp_to_ns(msg.header.stamp) != self._k * self._dt_ns:
            return  # an answer to an earlier step (or from before a reset): ignore
        self._u = u
        self._advance()

    def _on_lockstep_timer(self) -> None:
        if self._held:
            self._publish_step()
            if self.max_steps and self._k >= self.max_steps:
                self._waiting = False  # the step after the last: shown, not run (paused)
            return
        if not self._waiting:
            return
        graph = self._graph_state()
        elapsed = time.monotonic() - self._published_at
        if graph != self._graph:
            self._publish_step()  # a controller or subscriber (dis)appeared: offer step k again
            return
        if elapsed < self.command_timeout:
            return
        if graph[0] == 0:
            self.get_logger().info(
                "waiting for a controller publishing on cmd/wrench", throttle_duration_sec=5.0
            )
            self._publish_step()
            return
        if self._retries < self.max_retries:
            self._retries += 1
            self.get_logger().warn(
                f"no command for step {self._k} within {self.command_timeout} s; "
                f"re-publishing (retry {self._retries}/{self.max_retries})",
                throttle_duration_sec=1.0,
            )
            self._publish_step()
            return
        self.timeouts += 1
        self.get_logger().warn(
            f"no command for step {self._k} after {self.max_retries} retries; holding the last "
            f"command {self._u.tolist()} ({self.timeouts} time-outs so far)",
            throttle_duration_sec=1.0,
        )
        self._advance()

    def _on_realtime_tick(self) -> None:
        if not self._started:
            return
        stale = time.monotonic() - self._last_cmd_time > self.command_timeout
        if stale and not self._stale:
            self.get_logger().warn(
                f"no valid command for {self.command_timeout} s: applying hover thrust, zero torques"
            )
        self._stale = stale
        self._integrate(self._hover if stale else self._u)
        self._publish_step()

    # -- reset ----------------------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._x = hover_state(self._initial_position, self._initial_yaw)
        self._u = self._hover.copy()
        self._k = 0
        self._retries = 0
        self._last_cmd_time = -math.inf
        self._diverged_logged = False
        self._started = True
        self._publish_step()
        response.success = True
        response.message = (
            f"reset: step 0, position {self._initial_position.tolist()}, yaw {self._initial_yaw}"
            + (", sim time 0" if self.mode == "lockstep" else "")
        )
        self.get_logger().info(response.message, throttle_duration_sec=5.0)
        return response


def main(args: list[str] | None = None) -> int:
    """Run the plant until SIGINT / SIGTERM; exit code 1 on invalid parameters."""
    return common.run_node(PlantNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
