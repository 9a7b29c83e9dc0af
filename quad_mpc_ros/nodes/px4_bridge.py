# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``px4_bridge``: the MPC guidance to PX4 over its ROS 2 interface (uXRCE-DDS, px4_msgs).

Needs px4_msgs (not on PyPI: build github.com/PX4/px4_msgs, the branch of your PX4 version, in
the colcon workspace); without it the node exits with one error line (exit code 1).

Subscribes ``<fmu_prefix>/out/vehicle_odometry`` (VehicleOdometry, NED/FRD) and publishes
``odom`` (nav_msgs/Odometry, ENU/FLU); subscribes ``cmd/attitude``, ``cmd/body_rate`` and
``cmd/wrench`` (the encodings of mavlink_bridge, docs/flight-controllers.md) and streams
OffboardControlMode (proof of life) with VehicleAttitudeSetpoint (``setpoint: attitude``) or
VehicleRatesSetpoint (``setpoint: body_rate``) at ``stream_rate`` Hz until the guidance is
silent for ``command_timeout`` s (then nothing: PX4 leaves offboard on its own failsafe). Never
arms or switches mode: ``px4/request_offboard`` (std_srvs/Trigger) sends VehicleCommand
DO_SET_MODE OFFBOARD. Field conversions: quad_mpc_ros/flight/px4_fields.py.
"""
from __future__ import annotations

import importlib
import sys
import time
from typing import Any

from ..core.errors import QuadMpcError
from .cli_help import exit_on_help, usage_from_doc

NODE_NAME = "px4_bridge"
MISSING = ("px4_msgs is not installed (it is not on PyPI: build github.com/PX4/px4_msgs for your "
           "PX4 version in your colcon workspace and source it), or use mavlink_bridge")


#: optional ROS package, deliberately not in package.xml: it has no rosdep key (it is not
#: released in rosdistro), and a key that does not resolve stops ``rosdep install``
PX4_MSGS = "px4_msgs"


def load_px4_msgs() -> Any | None:
    """The ``px4_msgs.msg`` module, or None when it is not installed."""
    try:
        return importlib.import_module(f"{PX4_MSGS}.msg")
    except ImportError:
        return None


def _fill(msg_type: Any, fields: dict[str, Any]) -> Any:
    """A ``msg_type`` with ``fields`` set (fields this px4_msgs version lacks are skipped)."""
    msg = msg_type()
    for key, value in fields.items():
        if hasattr(msg, key):
            setattr(msg, key, value)
    return msg


def _build_node(px4: Any):  # the node class needs px4_msgs, imported late
    import rclpy  # noqa: F401
    from geometry_msgs.msg import QuaternionStamped, TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_srvs.srv import Trigger

    from ..core.control.offboard import OffboardStream
    from ..core.model import ned
    from ..core.model.params import QuadParams
    from ..flight import mavlink_codec as codec
    from ..flight import px4_fields

    class Px4Bridge(Node):
        def __init__(self) -> None:
            super().__init__(NODE_NAME)
            d = {"fmu_prefix": "/fmu", "setpoint": "attitude", "mass": QuadParams().m,
                 "hover_throttle": 0.5, "thrust_curve": 0.0, "command_timeout": 0.5,
                 "stream_rate": 20.0, "world_frame": "world", "body_frame": "base_link"}
            p = self.p = {k: self.declare_parameter(k, v).value for k, v in d.items()}
            if p["setpoint"] not in ("attitude", "body_rate"):
                raise QuadMpcError(f"setpoint must be attitude or body_rate, got {p['setpoint']!r}")
            self.thrust = ned.ThrustModel(float(p["mass"]), float(p["hover_throttle"]),
                                          float(p["thrust_curve"]))
            self.stream: OffboardStream = OffboardStream(1.0 / float(p["stream_rate"]),
                                                         float(p["command_timeout"]))
            self._parts = codec.CommandParts(self.stream.command_timeout)
            best_effort = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
            fmu = p["fmu_prefix"].rstrip("/")
            pub = lambda t, name: self.create_publisher(t, f"{fmu}/in/{name}", 10)  # noqa: E731
            self.mode_pub = pub(px4.OffboardControlMode, "offboard_control_mode")
            self.att_pub = pub(px4.VehicleAttitudeSetpoint, "vehicle_attitude_setpoint")
            self.rate_pub = pub(px4.VehicleRatesSetpoint, "vehicle_rates_setpoint")
            self.cmd_pub = pub(px4.VehicleCommand, "vehicle_command")
            self.odom_pub = self.create_publisher(Odometry, "odom", 10)
            self.create_subscription(px4.VehicleOdometry, f"{fmu}/out/vehicle_odometry", self._on_odom,
                                     best_effort)
            self.create_subscription(QuaternionStamped, "cmd/attitude", self._on_attitude, 10)
            self.create_subscription(TwistStamped, "cmd/body_rate", self._on_body_rate, 10)
            self.create_subscription(WrenchStamped, "cmd/wrench", self._on_wrench, 10)
            self.create_service(Trigger, "px4/request_offboard", self._on_request)
            self.create_timer(0.01, self._tick)

        def _us(self) -> int:
            return ned.ns_to_us(self.get_clock().now().nanoseconds)

        def _on_attitude(self, m: QuaternionStamped) -> None:
            q = m.quaternion
            self._update("attitude", (q.x, q.y, q.z, q.w))

        def _on_body_rate(self, m) -> None:
            self._update("rates", (m.twist.angular.x, m.twist.angular.y, m.twist.angular.z))
            self._update("thrust", m.twist.linear.z)

        def _on_wrench(self, m) -> None:
            if "rates" not in self._parts.parts:
                self._update("thrust", m.wrench.force.z)

        def _update(self, key: str, value: Any) -> None:
            now = time.monotonic()
            if (command := self._parts.update(key, value, now)) is not None:
                self.stream.command(now, command)

        def _tick(self) -> None:
            cmd = self.stream.tick(time.monotonic())
            if cmd is None:
                return
            ts, kind = self._us(), self.p["setpoint"]
            try:
                if kind == "attitude":
                    f = px4_fields.vehicle_attitude_setpoint(cmd, self.thrust, ts)
                    sp = _fill(px4.VehicleAttitudeSetpoint, f)
                else:
                    f = px4_fields.vehicle_rates_setpoint(cmd, self.thrust, ts)
                    sp = _fill(px4.VehicleRatesSetpoint, f)
            except QuadMpcError as exc:
                self.get_logger().warn(f"setpoint not sent: {exc}", throttle_duration_sec=1.0)
                return
            self.mode_pub.publish(_fill(px4.OffboardControlMode, px4_fields.offboard_control_mode(ts, kind)))
            (self.att_pub if kind == "attitude" else self.rate_pub).publish(sp)

        def _on_odom(self, m) -> None:
            fields = {k: getattr(m, k) for k in m.get_fields_and_field_types()}
            try:
                s = px4_fields.odometry_from_vehicle_odometry(fields)
            except QuadMpcError as exc:
                self.get_logger().warn(f"VehicleOdometry dropped: {exc}", throttle_duration_sec=1.0)
                return
            out = Odometry()
            out.header.stamp = self.get_clock().now().to_msg()
            out.header.frame_id, out.child_frame_id = self.p["world_frame"], self.p["body_frame"]
            pp, o = out.pose.pose.position, out.pose.pose.orientation
            pp.x, pp.y, pp.z = s.position
            o.x, o.y, o.z, o.w = s.quaternion
            v, w = out.twist.twist.linear, out.twist.twist.angular
            v.x, v.y, v.z = s.v_body
            w.x, w.y, w.z = s.omega_body
            self.odom_pub.publish(out)

        def _on_request(self, request, response):
            command, params = codec.offboard_mode_command("px4")
            fields: dict[str, Any] = {"timestamp": self._us(), "command": command, "target_system": 1,
                      "target_component": 1, "source_system": 1, "source_component": 1,
                      "from_external": True}
            fields.update({f"param{i + 1}": float(v) for i, v in enumerate(params)})
            self.cmd_pub.publish(_fill(px4.VehicleCommand, fields))
            response.success, response.message = True, "requested PX4 OFFBOARD"
            return response

    return Px4Bridge


def main(args: list[str] | None = None) -> int:
    """Run the bridge until SIGINT / SIGTERM (nodes.process); px4_msgs missing or bad
    parameters: one error line, exit code 1."""
    exit_on_help(args, usage_from_doc(NODE_NAME, __doc__))
    px4 = load_px4_msgs()
    if px4 is None:
        print(f"[{NODE_NAME}] error: {MISSING}", file=sys.stderr, flush=True)
        return 1
    from .process import NodeProgram, run_node  # rclpy: only once px4_msgs is there

    return run_node(NodeProgram(_build_node(px4), NODE_NAME, startup_errors=(QuadMpcError, ValueError),
                                error_line=lambda exc: f"error: {exc}", fatal=False, executor="single"),
                    args)


if __name__ == "__main__":
    sys.exit(main())
