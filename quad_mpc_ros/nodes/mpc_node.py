"""``mpc_guidance`` node (executable ``mpc_node``): the dual-mode MPC (core ``MPC``) on ROS topics.

Topics (all relative):

- subscribes ``odom`` (nav_msgs/Odometry, REP-147) and ``setpoint`` (geometry_msgs/PoseStamped:
  position + yaw of the orientation, in ``world_frame``);
- publishes, for every odometry message, ``cmd/wrench`` (geometry_msgs/WrenchStamped, body
  frame, header stamp = the odometry's stamp; published first), ``mpc/perturbation``
  (std_msgs/Float64MultiArray, g_0..g_{N-1} as (N, 4): dims ``step`` (N) and ``input`` (4)),
  ``mpc/predicted_path`` (nav_msgs/Path, the predicted X_1..X_N, stamps odom + k dt) and
  ``mpc/status`` (diagnostic_msgs/DiagnosticArray, one status; keys: ``stamp``, ``status``,
  ``method``, ``iterations``, ``solve_time``, ``stage_cost``, ``cost``, ``solves``,
  ``fallback_count``, ``invalid_odom_count``, ``rejected_setpoints``, ``stale``, ``odom_age``,
  ``target``, ``last_problem``).

Odometry -> state: the quaternion gives the ZYX Euler angles, the body twist is turned back into
world velocity and Euler rates (:mod:`quad_mpc_ros.core.frames`), so a state published by
``plant_node`` is reconstructed to rounding error and the closed loop equals the offline episode.
In lockstep, the stamp of an odometry message going backwards (the plant's ``reset`` restarts sim
time at 0) starts a new episode: the MPC drops its warm start and solver state, exactly as a fresh
offline episode does. An odometry message with the same stamp and state as the previous one (a
lockstep retry) is answered with the same command, without solving again.

Bad odometry (documented behaviour): non-finite values, a quaternion of norm far from 1, a
position beyond ``odom_max_position`` (m, any axis), a speed beyond ``odom_max_speed`` (m/s) or a
body rate beyond ``odom_max_rate`` (rad/s) is not given to the solver. The node publishes the
hover command [m g clipped to the U1 limits, 0, 0, 0] stamped like the odometry (so a lockstep
plant goes on, and no non-finite command is ever sent), reports it in ``mpc/status`` (level WARN,
``invalid_odom_count``, ``last_problem``) and logs it (throttled).

Stale odometry: a steady (wall) clock timer checks the age of the last odometry; after
``odom_timeout`` s without one, ``mpc/status`` is published with level STALE and ``stale: true``
(repeated while stale), and one warning is logged.

Setpoints: non-finite ones, or ones in another frame than ``world_frame`` (no tf here), are
rejected (logged, counted). A setpoint farther than ``max_setpoint_distance`` (m) from the
vehicle (its last valid odometry position; before any, from the current target) is clamped onto
the sphere of that radius around the vehicle, in the same direction, and logged. A zero
quaternion keeps the current target yaw.

Parameters: ``q_weights`` (12) and ``r_weights`` (4): live; a change is validated in the
parameter callback (length, finite, >= 0, q not all zero; the gain must exist) and rejected with
the reason otherwise, keeping the old weights; a valid change rebuilds the QP and applies from
the next solve. ``target`` ([x, y, z] or [x, y, z, yaw], live, not clamped; replaced by later
setpoints and vice versa). Read-only: ``vehicle.*``, ``limits.*``, ``dt``, ``horizon``,
``solver`` (daqp|osqp), ``discretization`` (euler|zoh), ``max_setpoint_distance`` (20 m),
``odom_timeout`` (1 s), ``odom_max_position`` (1e4 m), ``odom_max_speed`` (100 m/s),
``odom_max_rate`` (100 rad/s), ``publish_path`` / ``publish_perturbation`` (true),
``world_frame`` (world), ``body_frame`` (base_link). Invalid values at start-up: one error line,
exit code 1.
"""
from __future__ import annotations

import array
import math
import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ..core import frames
from ..core.mpc import MPC, MpcOptions, MpcSolution
from ..core.weights import PAPER_LEARNED, validate_weights
from . import common
from .common import CONTROL_QOS, MONITOR_QOS

NODE_NAME = "mpc_guidance"


class MpcNode(Node):
    """MPC guidance; see the module docstring for topics, behaviour and parameters."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        d = common.declare
        self.params = common.vehicle_parameters(self, horizon=True)
        q = common.as_float_list(
            d(self, "q_weights", PAPER_LEARNED.q.tolist(), "Q_i diagonal (12)", read_only=False),
            "q_weights",
        )
        r = common.as_float_list(
            d(self, "r_weights", PAPER_LEARNED.r.tolist(), "R_i diagonal (4)", read_only=False),
            "r_weights",
        )
        try:
            validate_weights(q, r)
        except ValueError as exc:
            raise common.ConfigError(f"q_weights / r_weights: {exc}") from None
        self._target = self._parse_target(
            d(self, "target", [0.0, 0.0, 0.0, 0.0], "target [x, y, z(, yaw)] (m, rad)", read_only=False)
        )
        solver = common.as_choice(d(self, "solver", "daqp", "QP back-end"), "solver", ("daqp", "osqp"))
        disc = common.as_choice(
            d(self, "discretization", "euler", "euler | zoh"), "discretization", ("euler", "zoh")
        )
        self.max_setpoint_distance = common.as_float(
            d(self, "max_setpoint_distance", 20.0, "setpoints are clamped to this distance (m)"),
            "max_setpoint_distance", positive=True,
        )
        self.odom_timeout = common.as_float(
            d(self, "odom_timeout", 1.0, "wall s without odometry before the status is stale"),
            "odom_timeout", positive=True,
        )
        self.odom_max_position = common.as_float(
            d(self, "odom_max_position", 1e4, "odometry position bound (m)"), "odom_max_position",
            positive=True,
        )
        self.odom_max_speed = common.as_float(
            d(self, "odom_max_speed", 100.0, "odometry speed bound (m/s)"), "odom_max_speed", positive=True
        )
        self.odom_max_rate = common.as_float(
            d(self, "odom_max_rate", 100.0, "odometry body-rate bound (rad/s)"), "odom_max_rate",
            positive=True,
        )
        self.publish_path = bool(d(self, "publish_path", True, "publish mpc/predicted_path"))
        self.publish_perturbation = bool(d(self, "publish_perturbation", True, "publish mpc/perturbation"))
        self.world_frame = str(d(self, "world_frame", "world", "frame of odometry and setpoints"))
        self.body_frame = str(d(self, "body_frame", "base_link", "frame of the wrench"))
        try:
            self.mpc = MPC(self.params, q, r, options=MpcOptions(discretization=disc, solver=solver))
            self.mpc.prepare()  # QP set-up now, not in the first constrained control step
        except (ValueError, ImportError, np.linalg.LinAlgError) as exc:
            raise common.ConfigError(f"cannot set up the MPC: {exc}") from None
        self._hover = np.array([
            min(max(self.params.hover_thrust, self.params.limits.u1_min), self.params.limits.u1_max),
            0.0, 0.0, 0.0,
        ])
        self._dt_ns = common.seconds_to_ns(self.params.dt)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        # counters and last-step memory
        self.solves = 0
        self.fallback_count = 0
        self.invalid_odom_count = 0
        self.rejected_setpoints = 0
        self.episodes = 0
        self._pending: tuple[np.ndarray, np.ndarray] | None = None  # weights for the next solve
        self._fresh = True  # no solve since the MPC was (re)built
        self._reverting = False
        self._last_ns: int | None = None  # stamp of the last answered odometry (retry detection)
        self._latest_ns: int | None = None  # stamp of the last valid odometry (reset detection)
        self._last_state: np.ndarray | None = None
        self._last_cmd: WrenchStamped | None = None
        self._last_solution: MpcSolution | None = None
        self._last_problem = ""
        self._position: np.ndarray | None = None
        self._last_odom_time = time.monotonic()
        self._stale = False
        self._status_name = f"{self.get_fully_qualified_name()}: mpc"
        self._path: Path | None = None

        self._cmd_pub = self.create_publisher(WrenchStamped, "cmd/wrench", CONTROL_QOS)
        self._pert_pub = self.create_publisher(Float64MultiArray, "mpc/perturbation", MONITOR_QOS)
        self._path_pub = self.create_publisher(Path, "mpc/predicted_path", MONITOR_QOS)
        self._status_pub = self.create_publisher(DiagnosticArray, "mpc/status", MONITOR_QOS)
        self.create_subscription(Odometry, "odom", self._on_odom, CONTROL_QOS)
        self.create_subscription(PoseStamped, "setpoint", self._on_setpoint, MONITOR_QOS)
        self.create_timer(min(0.25, self.odom_timeout / 2.0), self._check_stale, clock=common.steady_clock())
        self.get_logger().info(
            f"MPC N={self.mpc.horizon}, T={self.mpc.dt} s, {solver}/{disc}, q={q.tolist()}, "
            f"r={r.tolist()}, target={self._target.tolist()}"
        )

    # -- parameters ---------------------------------------------------------------------
    @staticmethod
    def _parse_target(value: Any) -> np.ndarray:
        t = common.as_float_list(value, "target", (3, 4))
        return np.append(t, 0.0) if t.size == 3 else t

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate weights/target changes; accept them only if all are valid (else keep old).

        Weights are checked for shape, sign, finiteness and for the existence of the LQR gain
        (DARE); the QP is rebuilt once, before the next solve (so setting q and r one after the
        other costs one rebuild).
        """
        if self._reverting:
            return SetParametersResult(successful=True)
        q, r = self._wanted_weights()
        target = None
        names = {p.name for p in params}
        try:
            for p in params:
                if p.name == "q_weights":
                    q = common.as_float_list(p.value, "q_weights")
                elif p.name == "r_weights":
                    r = common.as_float_list(p.value, "r_weights")
                elif p.name == "target":
                    target = self._parse_target(p.value)
            if names & {"q_weights", "r_weights"}:
                q, r = validate_weights(q, r)
                self.mpc.check_weights(q, r, float(self._target[3] if target is None else target[3]))
        except (ValueError, np.linalg.LinAlgError) as exc:
            reason = f"rejected: {exc}"
            self.get_logger().warn(f"parameter change {sorted(names)} {reason}")
            return SetParametersResult(successful=False, reason=reason)
        if target is not None:
            self._target = target
        if names & {"q_weights", "r_weights"}:
            self._pending = (q, r)
            self._last_ns = None  # a retry after a change must be solved again
            self.get_logger().info(
                f"weights set (from the next solve): q={q.tolist()}, r={r.tolist()}",
                throttle_duration_sec=2.0,
            )
        return SetParametersResult(successful=True)

    def _wanted_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """The weights the next solve uses: pending ones if any, else the MPC's."""
        return self._pending if self._pending is not None else (self.mpc.q, self.mpc.r)

    def _apply_pending(self) -> None:
        """Rebuild the MPC for pending weights (or a new episode); revert parameters on failure."""
        q, r = self._pending
        self._pending = None
        try:
            self.mpc.set_weights(q, r)
            self.mpc.prepare()
            self._fresh = True
        except (ValueError, np.linalg.LinAlgError) as exc:
            self._last_problem = f"weights q={q.tolist()}, r={r.tolist()} not applied: {exc}"
            self.get_logger().error(self._last_problem + "; keeping the previous weights")
            self._reverting = True
            try:
                self.set_parameters([
                    Parameter("q_weights", Parameter.Type.DOUBLE_ARRAY, self.mpc.q.tolist()),
                    Parameter("r_weights", Parameter.Type.DOUBLE_ARRAY, self.mpc.r.tolist()),
                ])
            finally:
                self._reverting = False

    @property
    def target(self) -> np.ndarray:
        """Current target (4,): position (m) and yaw (rad)."""
        return self._target.copy()

    # -- odometry -> command --------------------------------------------------------------
    def _check_odometry(self, x: np.ndarray, msg: Odometry) -> None:
        """Range checks on a finite state; ValueError with the reason."""
        if np.max(np.abs(x[0:3])) > self.odom_max_position:
            raise ValueError(f"position {x[0:3].tolist()} beyond odom_max_position")
        v = msg.twist.twist.linear
        if math.sqrt(v.x * v.x + v.y * v.y + v.z * v.z) > self.odom_max_speed:
            raise ValueError("speed beyond odom_max_speed")
        w = msg.twist.twist.angular
        if max(abs(w.x), abs(w.y), abs(w.z)) > self.odom_max_rate:
            raise ValueError("body rate beyond odom_max_rate")

    def _on_odom(self, msg: Odometry) -> None:
        self._last_odom_time = time.monotonic()
        if self._stale:
            self._stale = False
            self.get_logger().info("odometry is back")
        stamp = msg.header.stamp
        ns = common.stamp_to_ns(stamp)
        try:
            x = common.odometry_to_state(msg)
            self._check_odometry(x, msg)
        except ValueError as exc:
            self._on_bad_odometry(msg, str(exc))
            return
        if ns == self._last_ns and self._last_cmd is not None and np.array_equal(x, self._last_state):
            self._cmd_pub.publish(self._last_cmd)  # lockstep retry: same answer, no new solve
            return
        if self._latest_ns is not None and ns < self._latest_ns:
            # sim time went back (the plant's reset): a new episode; start from a fresh solver
            # (no warm start), exactly like a new offline episode
            self.episodes += 1
            if self._pending is None and not self._fresh:
                self.mpc.reset()
                self.mpc.prepare()
                self._fresh = True
            self.get_logger().info(
                "odometry time went backwards (plant reset?): new episode, warm start cleared",
                throttle_duration_sec=2.0,
            )
        self._latest_ns = ns
        self._position = x[0:3].copy()
        if self._pending is not None:
            self._apply_pending()
        self._fresh = False
        try:
            sol = self.mpc.solve(x, self._target)
        except (ValueError, np.linalg.LinAlgError) as exc:  # cannot happen for checked input
            self._on_bad_odometry(msg, f"solver error: {exc}")
            return
        cmd = common.u_to_wrench(sol.u, self.params.l, stamp, self.body_frame)
        self._cmd_pub.publish(cmd)
        self.solves += 1
        if sol.fallback:
            self.fallback_count += 1
            self._last_problem = sol.status
            self.get_logger().warn(f"MPC fallback: {sol.status}", throttle_duration_sec=1.0)
        self._last_ns, self._last_state, self._last_cmd, self._last_solution = ns, x, cmd, sol
        if self.publish_perturbation:
            self._pert_pub.publish(self._perturbation_msg(sol.g))
        if self.publish_path:
            self._path_pub.publish(self._path_msg(sol, ns))
        level = DiagnosticStatus.WARN if sol.fallback else DiagnosticStatus.OK
        self._publish_status(stamp, level, sol.status, sol)

    def _on_bad_odometry(self, msg: Odometry, reason: str) -> None:
        self.invalid_odom_count += 1
        self._last_problem = f"invalid odometry: {reason}"
        self.get_logger().warn(
            f"invalid odometry ({reason}); sending the hover command "
            f"({self.invalid_odom_count} so far)", throttle_duration_sec=1.0,
        )
        stamp = msg.header.stamp
        self._cmd_pub.publish(common.u_to_wrench(self._hover, self.params.l, stamp, self.body_frame))
        self._last_ns = None
        self._publish_status(stamp, DiagnosticStatus.WARN, self._last_problem, None)

    def _perturbation_msg(self, g: np.ndarray) -> Float64MultiArray:
        n = g.shape[0]
        msg = Float64MultiArray()
        msg.layout.dim = [
            MultiArrayDimension(label="step", size=n, stride=n * 4),
            MultiArrayDimension(label="input", size=4, stride=4),
        ]
        msg.layout.data_offset = 0
        data = array.array("d")
        data.frombytes(np.ascontiguousarray(g, dtype=float).tobytes())
        msg.data = data
        return msg

    def _path_msg(self, sol: MpcSolution, ns: int) -> Path:
        """The predicted path; one message is reused (publish serialises it at once)."""
        if self._path is None or len(self._path.poses) != len(sol.predicted_states):
            self._path = Path()
            self._path.header.frame_id = self.world_frame
            self._path.poses = [PoseStamped() for _ in sol.predicted_states]
            for ps in self._path.poses:
                ps.header.frame_id = self.world_frame
        msg = self._path
        msg.header.stamp = common.ns_to_stamp(ns)
        for k, (ps, xk) in enumerate(zip(msg.poses, sol.predicted_states.tolist()), start=1):
            sec, nsec = divmod(ns + k * self._dt_ns, 1_000_000_000)
            ps.header.stamp.sec, ps.header.stamp.nanosec = sec, nsec
            p = ps.pose.position
            p.x, p.y, p.z = xk[0], xk[1], xk[2]
            o = ps.pose.orientation
            o.x, o.y, o.z, o.w = frames.quaternion_tuple(xk[3], xk[4], xk[5])
        return msg

    def _publish_status(self, stamp, level: bytes, message: str, sol: MpcSolution | None) -> None:
        age = time.monotonic() - self._last_odom_time
        values: dict[str, Any] = {
            "stamp": f"{stamp.sec}.{stamp.nanosec:09d}" if stamp is not None else "",
            "status": sol.status if sol is not None else message,
            "method": sol.method if sol is not None else "none",
            "iterations": sol.iterations if sol is not None else 0,
            "solve_time": float(sol.solve_time) if sol is not None else 0.0,
            "stage_cost": float(sol.stage_cost) if sol is not None else math.nan,
            "cost": float(sol.cost) if sol is not None else math.nan,
            "solves": self.solves,
            "fallback_count": self.fallback_count,
            "invalid_odom_count": self.invalid_odom_count,
            "rejected_setpoints": self.rejected_setpoints,
            "stale": self._stale,
            "odom_age": float(age),
            "target": self._target.tolist(),
            "last_problem": self._last_problem,
        }
        arr = DiagnosticArray()
        if stamp is not None:
            arr.header.stamp = stamp
        arr.status = [common.diagnostic_status(self._status_name, level, message, values)]
        self._status_pub.publish(arr)

    def _check_stale(self) -> None:
        age = time.monotonic() - self._last_odom_time
        if age <= self.odom_timeout:
            return
        if not self._stale:
            self.get_logger().warn(f"no odometry for {age:.1f} s: status stale")
        self._stale = True
        self._publish_status(None, DiagnosticStatus.STALE, f"no odometry for {age:.1f} s", None)

    # -- setpoints ------------------------------------------------------------------------
    def _on_setpoint(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        values = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
        frame = msg.header.frame_id
        reason = None
        if not all(math.isfinite(v) for v in values):
            reason = "non-finite values"
        elif frame not in ("", self.world_frame):
            reason = f"frame '{frame}' is not '{self.world_frame}'"
        if reason is not None:
            self.rejected_setpoints += 1
            self._last_problem = f"setpoint rejected: {reason}"
            self.get_logger().warn(f"setpoint rejected: {reason}", throttle_duration_sec=1.0)
            return
        goal = np.array([p.x, p.y, p.z])
        qn = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
        yaw = float(self._target[3]) if qn < 1e-9 else frames.yaw_from_quaternion([o.x, o.y, o.z, o.w])
        ref = self._position if self._position is not None else self._target[0:3]
        dist = float(np.linalg.norm(goal - ref))
        if dist > self.max_setpoint_distance:
            clamped = ref + (goal - ref) * (self.max_setpoint_distance / dist)
            self._last_problem = f"setpoint clamped: {dist:.2f} m > {self.max_setpoint_distance} m"
            self.get_logger().warn(
                f"setpoint {goal.tolist()} is {dist:.2f} m away (max {self.max_setpoint_distance} m): "
                f"clamped to {clamped.tolist()}", throttle_duration_sec=1.0,
            )
            goal = clamped
        self._target = np.append(goal, yaw)


def main(args: list[str] | None = None) -> int:
    """Run the MPC node until SIGINT / SIGTERM; exit code 1 on invalid parameters."""
    return common.run_node(MpcNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
