# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``mpc_guidance`` (executable ``mpc_node``): the dual-mode MPC as a managed (lifecycle) node.

Lifecycle (``change_state`` / ``get_state``; rclpy idiom, nodes.lifecycle): configure validates the
parameters, builds the MPC, sets the QP up and creates the topics; activate: commands flow;
deactivate: none (odometry ignored, lifecycle publishers silent); cleanup drops MPC, goal and
topics. ``autostart`` (true) configures and activates at start; invalid parameters then end
the node with one error line, exit code 1 (else configure fails with the reason).

Topics (relative; QoS overrides on all, config/qos_overrides.yaml): subscribes ``odom`` (Odometry,
REP-147; best effort, depth 5; taken serialised, conversions.decode_odometry), ``setpoint``
(PoseStamped) and ``trajectory`` (MultiDOFJointTrajectory, mav_msgs style: timed transforms, optional
velocities / accelerations; times from the header stamp, node clock, stamp 0 = now), both in
``world_frame``; publishes per odometry ``cmd/wrench`` (body frame, odometry's stamp; ``cmd/attitude`` /
``cmd/body_rate`` with ``publish_attitude`` / ``publish_body_rate``, nodes.setpoint_messages) and, while
subscribed, ``mpc/status`` (DiagnosticArray, keys of mpc_status.StatusMessages.status_values),
``mpc/disturbance`` (Vector3Stamped: d̂, N, world frame; zeros in paper mode), ``mpc/perturbation`` (g,
(N, 4)), ``mpc/predicted_path``, ``mpc/markers``; ``/diagnostics`` ~1 Hz. Control runs on message
stamps, timers on a steady clock (per-vehicle ``-r /clock:=/<ns>/clock``).

Targets (core.trajectory.GuidanceTarget): hold the first odometry's pose (per episode) until a goal
(``setpoint``, ``target`` parameter [x, y, z(, yaw)]) or a ``trajectory`` comes; the newest wins, a
finished trajectory holds its last point. Far goals: a carrot ``max_setpoint_distance`` away; a
trajectory whose point now is farther is rejected (one the vehicle fell behind is rejoined by a
carrot). Rejections give the reason (``last_problem``) and count (``rejected_setpoints|trajectories``).
Protocol (core.control.control_loop): bad odometry gets the hover command; duplicates the same answer;
stamps back to the episode's first start a new one. Odometry frames other than ours: one WARN.

Parameters (mpc_parameters; defaults in config/mpc.yaml): live ``q_weights`` (12), ``r_weights`` (4)
(one build per valid change; read in ``weight_units``: ``physical`` | ``normalised``, scaled by the
vehicle), ``target``; read-only ``weight_units``, ``offset_free`` (false: the paper's method;
config/mpc.yaml: true), ``estimator.*`` (core EstimatorOptions), ``vehicle.*``, ``limits.*``, ``dt``,
``horizon``, ``solver``, ``discretization``, ``max_setpoint_distance`` (20 m), ``odom_timeout``,
``odom_max_*``, odometry at any rate (docs/maths.md §11.4: ``odom_gap``, ``odom_jitter_tolerance``;
``latency_compensation`` (false), ``compute_time``, ``max_latency``; ``command_rate`` Hz, 0: one command
per odometry message, else a timer on the newest), ``publish_path|perturbation|markers|disturbance``,
``world_frame`` (REP-105 ``odom``, ``map`` work), ``body_frame``, ``hardware_id``, ``autostart``. Floats
take integers, keep type. ``/diagnostics`` also gives ``last_callback_age_s`` (wall s since a callback).
"""
from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from .. import names
from ..core.control.control_loop import GuidanceLoop, StepResult
from ..core.control.guidance import parse_setpoint
from ..core.control.trajectory import GuidanceTarget
from ..core.errors import ConfigError
from . import conversions, mpc_messages, mpc_parameters
from .diagnostics import Liveness
from .lifecycle import ManagedEntities, publish_live
from .mpc_status import StatusMessages, StreamWarnings, UnsentStatus
from .parameters import NodeParameters
from .process import STARTUP_ERRORS, NodeProgram, ProcessHooks, run_main
from .qos import COMMAND_QOS, INPUT_QOS, MONITOR_QOS, ODOM_SUB_QOS
from .setpoint_messages import SetpointOutputs

NODE_NAME = names.MPC_NODE
SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class MpcNode(ProcessHooks, LifecycleNode):
    """MPC guidance; see the module docstring for topics, behaviour and parameters."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.parameters = NodeParameters(self)
        self.liveness = Liveness()
        self._entities = ManagedEntities(self, self.liveness)
        self.loop: GuidanceLoop | None = None
        self._error, self._declare_error = "", ""
        try:
            self.cfg = mpc_parameters.declare(self.parameters)
            self.params, self.frames = self.cfg.vehicle, (self.cfg.world_frame, self.cfg.body_frame)
            self.world_frame, self.body_frame = self.frames
        except STARTUP_ERRORS as exc:  # reported by configure (and exit 1 with autostart)
            self._declare_error = str(exc)
        self.add_on_set_parameters_callback(self.liveness.wrap(self._on_set_parameters))
        if bool(self.parameters.value("autostart")):
            if self.trigger_configure() != SUCCESS:
                raise ConfigError(self._error)
            self.trigger_activate()

    # -- lifecycle ------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            if self._declare_error:
                raise ConfigError(self._declare_error)
            self.loop = mpc_parameters.build_loop(self.parameters, self.cfg)
            self._error = ""
        except ConfigError as exc:
            self._error = str(exc)
            if not self.parameters.value("autostart"):
                self.get_logger().error(f"configure failed: {self._error}")
            return FAILURE
        self._create_entities()
        self.get_logger().info(f"configured: {mpc_parameters.describe(self.loop, self.cfg)}")
        return super().on_configure(state)

    def _create_entities(self) -> None:
        e = self._entities
        pub = e.lifecycle_publisher  # silent while inactive
        self._cmd_pub = pub(WrenchStamped, names.WRENCH, COMMAND_QOS)
        self._optional = {"perturbation": pub(Float64MultiArray, names.PERTURBATION, MONITOR_QOS),
                          "disturbance": pub(Vector3Stamped, names.DISTURBANCE, MONITOR_QOS),
                          "path": pub(Path, names.PREDICTED_PATH, MONITOR_QOS),
                          "markers": pub(MarkerArray, names.MARKERS, MONITOR_QOS)}
        self._status_pub = pub(DiagnosticArray, names.STATUS, MONITOR_QOS)
        self._diag_pub = e.publisher(DiagnosticArray, names.DIAGNOSTICS, MONITOR_QOS)  # also inactive
        e.subscription(Odometry, names.ODOM, self._on_odom, ODOM_SUB_QOS, raw=True)
        e.subscription(PoseStamped, names.SETPOINT, self._on_setpoint, INPUT_QOS)
        e.subscription(MultiDOFJointTrajectory, names.TRAJECTORY, self._on_trajectory, INPUT_QOS)
        e.timer(min(0.25, self.cfg.odom_timeout / 2.0), self._check_stale)
        e.timer(1.0, self._publish_diagnostics, live=False)  # it reports the liveness
        if self.cfg.command_rate > 0.0:
            e.timer(1.0 / self.cfg.command_rate, self._on_command_timer)
        self._newest: conversions.OdometryFields | None = None
        self._stream_warnings = StreamWarnings()  # first imperfections of the odometry stream
        self._unsent = UnsentStatus()  # a status that found no reader, for the step's re-send
        self._messages = StatusMessages(self.get_name(), self.get_fully_qualified_name(),
                                        self.cfg.hardware_id)
        self._path = mpc_messages.PathBuilder(self.world_frame, conversions.seconds_to_ns(self.params.dt))
        self._wrench = conversions.WrenchWriter(self.params.l, self.body_frame)
        self._setpoints = SetpointOutputs(e, self.cfg.publish["attitude"], self.cfg.publish["body_rate"],
                                          self.world_frame, self.body_frame)
        self._stale, self._frames_warned = False, False
        self._last_odom_time = time.monotonic()
        self._last_odom: conversions.OdometryFields | None = None  # its stamp: _now_stamp's floor

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        assert self.loop is not None  # activate follows configure (lifecycle)
        self.loop.restart()
        self._last_odom_time = time.monotonic()
        self.get_logger().info("active: commands flow")
        return super().on_activate(state)  # enables the lifecycle publishers

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().info("inactive: no commands")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._entities.destroy()
        self.loop = None
        return SUCCESS

    on_shutdown = on_cleanup

    # -- parameters -----------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Weight / target changes, checked (mpc_parameters.apply_changes); rejected: reason."""
        cfg = None if self._declare_error else self.cfg
        return mpc_parameters.apply_changes(self.parameters, cfg, self.loop, params, self.get_logger())

    # -- odometry -> command --------------------------------------------------------------
    def _on_odom(self, data: bytes) -> None:
        """Serialised odometry (a raw subscription; conversions.decode_odometry reads it)."""
        if (loop := self.loop) is None:  # an event still queued when cleanup destroyed the subscription
            return
        if not self._cmd_pub.is_activated:
            loop.ignore()  # counted in /diagnostics: inactive, no command
            return
        try:
            odo = conversions.decode_odometry(data)
        except ValueError as exc:
            self.get_logger().warn(f"{exc}: dropped", throttle_duration_sec=1.0)
            return
        self._last_odom_time, self._last_odom = time.monotonic(), odo
        if self.cfg.command_rate > 0.0:
            self._newest = odo  # answered by the command-rate timer
        else:
            self._answer(loop, odo)

    def _on_command_timer(self) -> None:  # command_rate: answer the newest odometry, if new
        newest, self._newest = self._newest, None
        if newest is not None and self.loop is not None and self._cmd_pub.is_activated:
            self._answer(self.loop, newest)

    def _answer(self, loop: GuidanceLoop, odo: conversions.OdometryFields) -> None:
        """One command for one odometry message (none for a dropped, out-of-order one). The
        outputs other than the command get the odometry's stamp from ``odo.make_stamp``: a
        message object is built only for an output that is sent."""
        self._note_odometry(odo)
        ns = odo.stamp_ns
        x = None
        try:
            x, v, w = conversions.state_input(odo.position, odo.orientation, odo.linear, odo.angular)
        except ValueError as exc:
            result = loop.invalid(ns, str(exc))
        else:
            now = self.get_clock().now().nanoseconds if self.cfg.latency.enabled else None
            result = loop.step(x, v, w, ns, now)
        for text in self._stream_warnings.new(loop.stream.counters):
            self.get_logger().warn(text)
        if result.kind == "dropped":
            return
        if not publish_live(self, self._cmd_pub, self._wrench.serialize(result.u, odo.sec, odo.nanosec)):
            return  # shutting down
        if self._setpoints.enabled:
            self._setpoints.publish(result, odo.stamp, float(x[5]) if x is not None else 0.0)
        if result.kind == "repeated":  # a re-sent step: its status too, if it found no reader
            if (unsent := self._unsent.take(ns)) is not None:
                self._unsent.note(ns, self._publish_status(*unsent), unsent)
            return
        if result.kind == "invalid":
            self.get_logger().warn(f"{loop.problems.last}; sending the hover command "
                                   f"({loop.invalid_odom_count} so far)", throttle_duration_sec=1.0)
            self._publish_status(odo.make_stamp, DiagnosticStatus.WARN, loop.problems.last, None)
            return
        self._report_solved(result, odo.make_stamp, ns)

    def _note_odometry(self, odo: conversions.OdometryFields) -> None:
        """Log odometry coming back after a stale period, and (once) frames other than ours."""
        if self._stale:
            self._stale = False
            self.get_logger().info("odometry is back")
        if not self._frames_warned and (text := conversions.odometry_frame_mismatch(odo, *self.frames)):
            self._frames_warned = True
            self.get_logger().warn(text)

    def _report_solved(self, result: StepResult, stamp: Callable[[], Time], ns: int) -> None:
        """The optional plan messages and the status of a solved step (``stamp()``: its stamp)."""
        if result.new_episode:
            self.get_logger().info("odometry time went backwards (plant reset?): new episode, warm start "
                                   "cleared", throttle_duration_sec=2.0)
        sol = result.solution
        assert sol is not None  # a solved step (not "invalid" / "repeated")
        mpc_messages.publish_optional(self._optional, self.cfg.publish, result, sol, self._path,
                                      self.world_frame, stamp, ns)
        if sol.fallback:
            self.get_logger().warn(f"MPC fallback: {sol.status}", throttle_duration_sec=1.0)
        level = DiagnosticStatus.WARN if sol.fallback else DiagnosticStatus.OK
        args = (stamp, level, sol.status, result)
        self._unsent.note(ns, self._publish_status(*args), args)

    def _publish_status(self, stamp: Callable[[], Time], level: bytes, message: str,
                        result: StepResult | None) -> bool:
        """``mpc/status`` stamped ``stamp()``: built only while someone subscribes (its
        key/values and the plan cost it reports cost ~0.3 ms per step); True if published.
        ``result``: a solved step or None."""
        if self.loop is None or not self._status_pub.get_subscription_count():
            return False
        age = time.monotonic() - self._last_odom_time
        self._status_pub.publish(self._messages.status(self.loop.status(result), stamp(), level, message,
                                                       self._stale, age))
        return True

    def _now_stamp(self) -> Time:
        """Node time (sim time with use_sim_time), never before the last odometry stamp."""
        last = self._last_odom.stamp if self._last_odom is not None else None
        return conversions.not_before(self.get_clock().now().to_msg(), last)

    def _check_stale(self) -> None:
        age = time.monotonic() - self._last_odom_time
        if self.loop is None or not self._cmd_pub.is_activated or age <= self.cfg.odom_timeout:
            return
        if not self._stale:
            self.get_logger().warn(f"no odometry for {age:.1f} s: status stale")
        self._stale = True
        self._publish_status(self._now_stamp, DiagnosticStatus.STALE, f"no odometry for {age:.1f} s", None)

    def _publish_diagnostics(self) -> None:
        if self.loop is not None:  # the timer exists while configured
            self._diag_pub.publish(self._messages.diagnostics(self.loop.status(), self._now_stamp(),
                                                              self._cmd_pub.is_activated, self._stale,
                                                              self.liveness.age()))

    # -- goals ----------------------------------------------------------------------------
    def _on_setpoint(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        self._take("setpoint", lambda target: target.set_goal(parse_setpoint(
            [p.x, p.y, p.z], [o.x, o.y, o.z, o.w], msg.header.frame_id, self.world_frame,
            target.current_yaw())))

    def _on_trajectory(self, msg: MultiDOFJointTrajectory) -> None:
        self._take("trajectory", lambda target: target.set_trajectory(
            mpc_messages.trajectory_points(msg, target.current_yaw())))

    def _take(self, kind: str, apply: Callable[[GuidanceTarget], None]) -> None:
        """Apply a setpoint / trajectory; a bad one is rejected with the reason (status, log)."""
        if (loop := self.loop) is None:  # the subscriptions exist while configured
            return
        target = mpc_parameters.guidance_target(loop)
        if reason := loop.take_goal(kind, lambda: apply(target)):
            self.get_logger().warn(reason, throttle_duration_sec=1.0)


def main(args: list[str] | None = None) -> int:
    """Run the MPC node until SIGINT / SIGTERM; exit code 1 on invalid parameters."""
    return run_main(NodeProgram(MpcNode, NODE_NAME), args, __doc__, "mpc_node")


if __name__ == "__main__":
    sys.exit(main())
