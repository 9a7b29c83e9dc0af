"""``mpc_guidance`` (executable ``mpc_node``): the dual-mode MPC as a managed (lifecycle) node.

Lifecycle (standard ``change_state`` / ``get_state`` services): configure validates the
parameters, builds the MPC and sets the QP solver up; activate lets commands flow (deactivate:
none; odometry is then ignored); cleanup drops MPC, goal and topics. ``autostart`` (true)
configures and activates at start, so a bare run flies; invalid parameters then end the node
with one error line and exit code 1 (without autostart, configure fails with that reason).

Topics (relative): subscribes ``odom`` (nav_msgs/Odometry, REP-147; best effort, depth 5:
matches reliable and best-effort publishers) and ``setpoint`` (geometry_msgs/PoseStamped in
``world_frame``); publishes per odometry ``cmd/wrench`` (WrenchStamped, body frame, stamp =
odometry stamp; reliable, keep-last 10), ``mpc/status`` (DiagnosticArray; keys ``stamp``,
``status``, ``method``, ``iterations``, ``solve_time``, ``stage_cost``, ``cost``, ``solves``,
``fallback_count``, ``invalid_odom_count``, ``rejected_setpoints``, ``stale``, ``odom_age``,
``target``, ``goal``, ``target_mode``, ``last_problem``) and, only while subscribed,
``mpc/perturbation`` (g as (N, 4)), ``mpc/predicted_path`` (Path) and ``mpc/markers``
(MarkerArray: target, carrot, horizon). ``/diagnostics`` at ~1 Hz (level OK / WARN with the
last problem / STALE without odometry; ``hardware_id``). QoS overrides are enabled on every
topic (``qos_overrides.<topic>.<publisher|subscription>.<history|depth|reliability>``, see
config/qos_overrides.yaml). Control runs on message stamps; timers use a steady clock, so the
node works with ``use_sim_time`` on a per-vehicle clock (``-r /clock:=/<ns>/clock``).

Targets (core.guidance.SetpointTarget): active without a goal, the node holds the position and
yaw of the first odometry (per episode). A goal comes from a ``setpoint`` or from the
``target`` parameter ([x, y, z(, yaw)], unset by default; when set, e.g. the paper scenario in
config/mpc.yaml, it is the goal; a later setpoint replaces it and vice versa). Each step the
MPC target is the goal clamped to ``max_setpoint_distance`` from the vehicle (a carrot), so far
goals are kept and reached. Bad input (core.control_loop): unusable odometry gets the hover
command (WARN, counted); lockstep retries are answered without a new solve; stamps going back
start a new episode (warm start cleared). Odometry frame ids other than ``world_frame`` /
``body_frame`` are logged once (one WARN) and used as they are.

Parameters: live ``q_weights`` (12), ``r_weights`` (4) (validated, one MPC build per change,
rejected changes keep the old weights), ``target``; read-only ``vehicle.*``, ``limits.*``,
``dt``, ``horizon``, ``solver`` (daqp|osqp), ``discretization`` (euler|zoh),
``max_setpoint_distance`` (20 m), ``odom_timeout`` (1 s), ``odom_max_position`` (1e4 m),
``odom_max_speed`` (100 m/s), ``odom_max_rate`` (100 rad/s), ``publish_path`` /
``publish_perturbation`` / ``publish_markers`` (true), ``world_frame`` (world; REP-105 ``odom``
or ``map`` by parameter), ``body_frame`` (base_link), ``hardware_id`` ('' = namespace),
``autostart`` (true). Float parameters take integers without changing type.
"""
from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from .. import names
from ..core.control_loop import GuidanceLoop, StepResult
from ..core.guidance import OdometryLimits, SetpointTarget, parse_setpoint
from ..core.mpc import MPC, MpcOptions
from ..core.weights import PAPER_LEARNED, validate_weights
from . import common, mpc_messages
from .common import COMMAND_QOS, MONITOR_QOS, ODOM_SUB_QOS

NODE_NAME = names.MPC_NODE
_FLOAT = {"max_setpoint_distance": (20.0, "carrot radius (m)"),
          "odom_timeout": (1.0, "wall s without odometry before the status is stale"),
          "odom_max_position": (1e4, "odometry position bound (m)"),
          "odom_max_speed": (100.0, "odometry speed bound (m/s)"),
          "odom_max_rate": (100.0, "odometry body-rate bound (rad/s)")}


class MpcNode(LifecycleNode):
    """MPC guidance; see the module docstring for topics, behaviour and parameters."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.loop: GuidanceLoop | None = None
        self._active, self._entities, self._error, self._declare_error = False, [], "", ""
        try:
            self._declare()
        except common.CONFIG_ERRORS as exc:  # reported by configure (and exit 1 with autostart)
            self._declare_error = str(exc)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        autostart = bool(self.get_parameter("autostart").value)
        if autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise common.ConfigError(self._error)
            self.trigger_activate()

    def _declare(self) -> None:
        d = common.declare
        d(self, "autostart", True, "configure and activate at start")
        common.declare_floats(self, "target", Parameter.Type.DOUBLE_ARRAY, None,
                              "explicit goal [x, y, z(, yaw)] (m, rad); unset: hold", read_only=False)
        self.q0 = d(self, "q_weights", PAPER_LEARNED.q.tolist(), "Q_i diagonal (12)", read_only=False)
        self.r0 = d(self, "r_weights", PAPER_LEARNED.r.tolist(), "R_i diagonal (4)", read_only=False)
        self.params = common.vehicle_parameters(self, horizon=True)
        self.solver = common.as_choice(d(self, "solver", "daqp", "QP back-end"), "solver", ("daqp", "osqp"))
        self.disc = common.as_choice(d(self, "discretization", "euler", "euler | zoh"), "discretization",
                                     ("euler", "zoh"))
        self.cfg = {k: common.as_float(d(self, k, v, doc), k, positive=True) for k, (v, doc) in _FLOAT.items()}
        self.publish = {k: bool(d(self, f"publish_{k}", True, f"publish mpc/{k}"))
                        for k in ("path", "perturbation", "markers")}
        self.world_frame = str(d(self, "world_frame", "world", "frame of odometry and setpoints"))
        self.body_frame = str(d(self, "body_frame", "base_link", "frame of the wrench"))
        hw = str(d(self, "hardware_id", "", "diagnostics hardware_id ('' = namespace)"))
        self.hardware_id = hw or self.get_namespace().strip("/") or self.get_name()

    # -- lifecycle ------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        self._error = ""
        try:
            if self._declare_error:
                raise common.ConfigError(self._declare_error)
            q, r = self._weights()
            mpc = MPC(self.params, q, r, options=MpcOptions(discretization=self.disc, solver=self.solver))
            mpc.prepare()  # QP set-up now, not in the first constrained control step
            source = SetpointTarget(self.cfg["max_setpoint_distance"])
            target = self.get_parameter("target").value
            if target is not None:
                source.set_goal(common.as_float_list(target, "target", (3, 4)))
        except common.ConfigError as exc:
            self._error = str(exc)
        except (ValueError, ImportError, np.linalg.LinAlgError) as exc:
            self._error = f"cannot set up the MPC: {exc}"
        if self._error:
            if not self.get_parameter("autostart").value:
                self.get_logger().error(f"configure failed: {self._error}")
            return TransitionCallbackReturn.FAILURE
        lim = OdometryLimits(self.cfg["odom_max_position"], self.cfg["odom_max_speed"], self.cfg["odom_max_rate"])
        self.loop = GuidanceLoop(mpc, source, lim)
        self._create_entities()
        self.get_logger().info(f"configured: MPC N={mpc.horizon}, T={mpc.dt} s, {self.solver}/{self.disc}, "
                               f"q={q.tolist()}, r={r.tolist()}, goal "
                               f"{'hold on start' if source.goal is None else source.goal.tolist()}")
        return TransitionCallbackReturn.SUCCESS

    def _weights(self) -> tuple[np.ndarray, np.ndarray]:
        """The q_weights / r_weights parameters, validated (ConfigError naming them)."""
        q = common.as_float_list(self.get_parameter("q_weights").value, "q_weights")
        r = common.as_float_list(self.get_parameter("r_weights").value, "r_weights")
        try:
            return validate_weights(q, r)
        except ValueError as exc:
            raise common.ConfigError(f"q_weights / r_weights: {exc}") from None

    def _create_entities(self) -> None:
        o = common.qos_overrides()
        pub = lambda t, n, q: self.create_publisher(t, n, q, qos_overriding_options=o)  # noqa: E731
        self._cmd_pub = pub(WrenchStamped, names.WRENCH, COMMAND_QOS)
        self._pert_pub = pub(Float64MultiArray, names.PERTURBATION, MONITOR_QOS)
        self._path_pub = pub(Path, names.PREDICTED_PATH, MONITOR_QOS)
        self._marker_pub = pub(MarkerArray, names.MARKERS, MONITOR_QOS)
        self._status_pub = pub(DiagnosticArray, names.STATUS, MONITOR_QOS)
        self._diag_pub = pub(DiagnosticArray, names.DIAGNOSTICS, MONITOR_QOS)
        subs = [self.create_subscription(Odometry, names.ODOM, self._on_odom, ODOM_SUB_QOS, qos_overriding_options=o),
                self.create_subscription(PoseStamped, names.SETPOINT, self._on_setpoint, MONITOR_QOS,
                                         qos_overriding_options=o)]
        steady = common.steady_clock()
        timers = [self.create_timer(min(0.25, self.cfg["odom_timeout"] / 2.0), self._check_stale, clock=steady),
                  self.create_timer(1.0, self._publish_diagnostics, clock=steady)]
        self._entities = [self._cmd_pub, self._pert_pub, self._path_pub, self._marker_pub, self._status_pub,
                          self._diag_pub, *subs, *timers]
        self._path = mpc_messages.PathBuilder(self.world_frame, common.seconds_to_ns(self.params.dt))
        self.rejected_setpoints, self._stale, self._frames_warned = 0, False, False
        self._last_odom_time, self._last_stamp, self._last_result = time.monotonic(), None, None

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.loop.restart()
        self._active, self._last_odom_time = True, time.monotonic()
        self.get_logger().info("active: commands flow")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._active = False
        self.get_logger().info("inactive: no commands")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        for e in self._entities:
            {"Timer": self.destroy_timer, "Subscription": self.destroy_subscription}.get(
                type(e).__name__, self.destroy_publisher)(e)
        self._entities, self.loop, self._active = [], None, False
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        return self.on_cleanup(state) if self.loop is not None else TransitionCallbackReturn.SUCCESS

    # -- parameters -----------------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate weight/target changes; one MPC build for a valid weight change (else the
        old weights stay and the reason is returned)."""
        new = {p.name: p.value for p in params if p.name in ("q_weights", "r_weights", "target")}
        try:
            target = None if new.get("target") is None else common.as_float_list(new["target"], "target", (3, 4))
            if "q_weights" in new or "r_weights" in new:
                q = common.as_float_list(new.get("q_weights", self.get_parameter("q_weights").value), "q_weights")
                r = common.as_float_list(new.get("r_weights", self.get_parameter("r_weights").value), "r_weights")
                if self.loop is not None:
                    self.loop.set_weights(q, r)
                    self.get_logger().info(f"weights set: q={q.tolist()}, r={r.tolist()}", throttle_duration_sec=2.0)
                else:
                    validate_weights(q, r)
        except (ValueError, np.linalg.LinAlgError) as exc:
            self.get_logger().warn(f"parameter change {sorted(new)} rejected: {exc}")
            return SetParametersResult(successful=False, reason=f"rejected: {exc}")
        if target is not None and self.loop is not None:
            self.loop.source.set_goal(target)
        return SetParametersResult(successful=True)

    # -- odometry -> command --------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        if not self._active:
            return
        self._last_odom_time, self._last_stamp = time.monotonic(), msg.header.stamp
        if self._stale:
            self._stale = False
            self.get_logger().info("odometry is back")
        self._check_frames(msg)
        ns = common.stamp_to_ns(msg.header.stamp)
        try:
            x = common.odometry_to_state(msg)
        except ValueError as exc:
            result = self.loop.invalid(ns, str(exc))
        else:
            _, _, v, w = common.odometry_arrays(msg)
            result = self.loop.step(x, v, w, ns)
        self._cmd_pub.publish(common.u_to_wrench(result.u, self.params.l, msg.header.stamp, self.body_frame))
        if result.kind == "repeated":
            return
        if result.kind == "invalid":
            self.get_logger().warn(f"{self.loop.problems.last}; sending the hover command "
                                   f"({self.loop.invalid_odom_count} so far)", throttle_duration_sec=1.0)
            self._publish_status(msg.header.stamp, DiagnosticStatus.WARN, self.loop.problems.last, None)
            return
        if result.new_episode:
            self.get_logger().info("odometry time went backwards (plant reset?): new episode, warm start "
                                   "cleared", throttle_duration_sec=2.0)
        self._last_result = result
        self._publish_optional(result, msg.header.stamp, ns)
        sol = result.solution
        if sol.fallback:
            self.get_logger().warn(f"MPC fallback: {sol.status}", throttle_duration_sec=1.0)
        self._publish_status(msg.header.stamp, DiagnosticStatus.WARN if sol.fallback else DiagnosticStatus.OK,
                             sol.status, result)

    def _publish_optional(self, result: StepResult, stamp, ns: int) -> None:
        """Perturbation, path and markers: built only while someone subscribes."""
        sol = result.solution
        if self.publish["perturbation"] and self._pert_pub.get_subscription_count():
            self._pert_pub.publish(mpc_messages.perturbation_msg(sol.g))
        if self.publish["path"] and self._path_pub.get_subscription_count():
            self._path_pub.publish(self._path.build(sol, ns))
        if self.publish["markers"] and self._marker_pub.get_subscription_count():
            self._marker_pub.publish(mpc_messages.markers_msg(result, self.world_frame, stamp))

    def _check_frames(self, msg: Odometry) -> None:
        got = (msg.header.frame_id, msg.child_frame_id)
        if got != (self.world_frame, self.body_frame) and not self._frames_warned:
            self._frames_warned = True
            self.get_logger().warn(
                f"odometry frames '{got[0]}' -> '{got[1]}' are not world_frame '{self.world_frame}' -> "
                f"body_frame '{self.body_frame}' (set these parameters; no tf here): used as they are")

    def _publish_status(self, stamp, level: bytes, message: str, result: StepResult | None) -> None:
        shown = result if result is not None else self._last_result
        values = mpc_messages.status_values(self.loop, stamp, None if result is None else result.solution,
                                            message, shown, self._stale, time.monotonic() - self._last_odom_time,
                                            self.rejected_setpoints)
        arr = DiagnosticArray()
        arr.header.stamp = stamp
        arr.status = [common.diagnostic_status(f"{self.get_fully_qualified_name()}: mpc", level, message,
                                               values, self.hardware_id)]
        self._status_pub.publish(arr)

    def _now_stamp(self):
        """Node time (sim time with use_sim_time), never before the last odometry stamp."""
        now = self.get_clock().now().to_msg()
        last = self._last_stamp
        return last if last is not None and common.stamp_to_ns(last) > common.stamp_to_ns(now) else now

    def _check_stale(self) -> None:
        age = time.monotonic() - self._last_odom_time
        if not self._active or age <= self.cfg["odom_timeout"]:
            return
        if not self._stale:
            self.get_logger().warn(f"no odometry for {age:.1f} s: status stale")
        self._stale = True
        self._publish_status(self._now_stamp(), DiagnosticStatus.STALE, f"no odometry for {age:.1f} s", None)

    def _publish_diagnostics(self) -> None:
        problem = self.loop.problems.last
        level, message = ((DiagnosticStatus.STALE, "no odometry") if self._stale and self._active else
                          (DiagnosticStatus.WARN, problem) if problem else
                          (DiagnosticStatus.OK, "active" if self._active else "inactive"))
        values = {"active": self._active, "solves": self.loop.solves, "fallback_count": self.loop.fallback_count,
                  "invalid_odom_count": self.loop.invalid_odom_count, "rejected_setpoints": self.rejected_setpoints,
                  "episodes": self.loop.episodes, "last_problem": problem}
        arr = DiagnosticArray()
        arr.header.stamp = self._now_stamp()
        arr.status = [common.diagnostic_status(f"{self.get_name()}: guidance", level, message, values,
                                               self.hardware_id)]
        self._diag_pub.publish(arr)

    # -- setpoints ------------------------------------------------------------------------
    def _on_setpoint(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        try:
            goal = parse_setpoint([p.x, p.y, p.z], [o.x, o.y, o.z, o.w], msg.header.frame_id,
                                  self.world_frame, self.loop.source.current_yaw())
        except ValueError as exc:
            self.rejected_setpoints += 1
            self.loop.problems.set("setpoint", f"setpoint rejected: {exc}")
            self.get_logger().warn(f"setpoint rejected: {exc}", throttle_duration_sec=1.0)
            return
        self.loop.problems.clear("setpoint")
        self.loop.source.set_goal(goal)


def main(args: list[str] | None = None) -> int:
    """Run the MPC node until SIGINT / SIGTERM; exit code 1 on invalid parameters."""
    if common.print_help_if_requested(args, __doc__, "mpc_node"):
        return 0
    return common.run_node(MpcNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
