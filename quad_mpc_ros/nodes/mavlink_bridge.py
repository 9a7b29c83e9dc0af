# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``mavlink_bridge``: the MPC guidance to a PX4 / ArduPilot autopilot over MAVLink 2.

Subscribes (relative names) ``cmd/attitude`` (geometry_msgs/QuaternionStamped: attitude
setpoint, body FLU -> world ENU), ``cmd/body_rate`` (geometry_msgs/TwistStamped: angular = body
rates rad/s FLU, linear.z = collective thrust N) and ``cmd/wrench`` (its force.z: the collective
thrust N, used when ``cmd/body_rate`` is absent); streams SET_ATTITUDE_TARGET (quaternion FRD ->
NED, body rates FRD, normalised thrust, core/model/ned.py ThrustModel from ``mass``,
``hover_throttle``, ``thrust_curve``) at ``stream_rate`` Hz, re-sending the latest command.
When the guidance is silent longer than ``command_timeout`` s it stops streaming (the
autopilot's failsafe takes over) and resumes with the next command (core/control/offboard.py).
Reads ODOMETRY (or LOCAL_POSITION_NED + ATTITUDE_QUATERNION), NED/FRD, and publishes ``odom``
(nav_msgs/Odometry, ENU/FLU, REP-147, stamped with the node clock at receipt). HEARTBEAT at 1 Hz.

Never arms and never changes mode on its own: the service ``mavlink/request_offboard``
(std_srvs/Trigger) sends MAV_CMD_DO_SET_MODE for ``autopilot``'s offboard mode (px4: OFFBOARD,
ardupilot: GUIDED). ``/diagnostics`` (1 Hz): stream state, the autopilot's mode and armed flag.

Parameters: ``connection`` (udpin:127.0.0.1:14540: loopback only), ``signing_key`` ('' = none;
64 hex digits or a passphrase: MAVLink 2 signing, unsigned input dropped), ``heartbeat_timeout``
(s to the first HEARTBEAT; then one error line, exit 1), ``command_timeout`` (0.5 s),
``stream_rate`` (20 Hz), ``mass`` (kg), ``hover_throttle``, ``thrust_curve``, ``target_system``,
``target_component``, ``autopilot``, ``world_frame``, ``body_frame``.
"""
from __future__ import annotations

import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import QuaternionStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_srvs.srv import Trigger

from ..core.control.offboard import TIMED_OUT, LinkMonitor, OffboardStream
from ..core.errors import QuadMpcError
from ..core.model import ned
from ..core.model.params import QuadParams
from ..flight import mavlink_codec as codec
from ..flight.mavlink_link import MavlinkLink, signing_key
from .cli_help import exit_on_help, usage_from_doc
from .process import NodeProgram, ProcessHooks, run_node

NODE_NAME = "mavlink_bridge"
DEFAULTS: dict[str, Any] = {
    "connection": "udpin:127.0.0.1:14540", "signing_key": "", "heartbeat_timeout": 10.0,
    "command_timeout": 0.5, "stream_rate": 20.0, "mass": QuadParams().m, "hover_throttle": 0.5,
    "thrust_curve": 0.0, "target_system": 1, "target_component": 1, "autopilot": "px4",
    "world_frame": "world", "body_frame": "base_link",
}


class MavlinkBridge(ProcessHooks, Node):
    """See the module docstring. Raises QuadMpcError (ConfigError / LinkError) from the
    constructor for bad parameters or a link that gives no heartbeat."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        p = {k: self.declare_parameter(k, v).value for k, v in DEFAULTS.items()}
        self.p = p
        if p["autopilot"] not in codec.AUTOPILOTS:
            raise QuadMpcError(f"autopilot must be one of {codec.AUTOPILOTS}, got {p['autopilot']!r}")
        self.thrust = ned.ThrustModel(float(p["mass"]), float(p["hover_throttle"]),
                                      float(p["thrust_curve"]))
        self.stream: OffboardStream[codec.AttitudeCommand] = OffboardStream(
            1.0 / float(p["stream_rate"]), float(p["command_timeout"]))
        self.monitor = LinkMonitor(3.0)
        self.link = MavlinkLink(p["connection"], key=signing_key(p["signing_key"]))
        self.link.wait_heartbeat(float(p["heartbeat_timeout"]), send=self.link.heartbeat)
        self._t0 = time.monotonic()
        self._parts = codec.CommandParts(self.stream.command_timeout)
        self._attitude_msg: dict[str, Any] | None = None
        self._was_timed_out = False
        self._last_poll, self._deferred = time.monotonic(), False
        self.odom_pub = self.create_publisher(Odometry, "odom", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(QuaternionStamped, "cmd/attitude", self._on_attitude, 10)
        self.create_subscription(TwistStamped, "cmd/body_rate", self._on_body_rate, 10)
        self.create_subscription(WrenchStamped, "cmd/wrench", self._on_wrench, 10)
        self.create_service(Trigger, "mavlink/request_offboard", self._on_request_offboard)
        self.create_timer(0.01, self._poll)
        self.create_timer(1.0, self._heartbeat)
        self.get_logger().info(f"MAVLink link up on {self.link.connection} "
                               f"({'signed' if self.link.signed else 'UNSIGNED'})")

    def close(self) -> None:
        """Close the MAVLink connection (nodes.process calls it before destroying the node)."""
        self.link.close()

    # -- guidance -> command ---------------------------------------------------------------
    def _on_attitude(self, msg: QuaternionStamped) -> None:
        q = msg.quaternion
        self._update("attitude", (q.x, q.y, q.z, q.w))

    def _on_body_rate(self, msg: TwistStamped) -> None:
        a = msg.twist.angular
        self._update("rates", (a.x, a.y, a.z))
        self._update("thrust", msg.twist.linear.z)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        if "rates" not in self._parts.parts:  # cmd/body_rate's thrust wins when it streams
            self._update("thrust", msg.wrench.force.z)

    def _update(self, key: str, value: Any) -> None:
        now = time.monotonic()
        if (command := self._parts.update(key, value, now)) is not None:
            self.stream.command(now, command)

    # -- link ------------------------------------------------------------------------------
    def _poll(self) -> None:
        now = time.monotonic()
        for msg in self.link.poll():
            self._on_mavlink(now, msg)
        # this process itself was starved (a loaded machine): the guidance's messages of that
        # time are still queued behind this timer, so their age is judged at the next tick
        # (once: a bridge starved at every tick still stops a dead guidance's stream)
        starved = now - self._last_poll > 0.1 and not self._deferred
        self._last_poll, self._deferred = now, starved
        cmd = self.stream.tick(now, defer_timeout=starved)
        if cmd is not None:
            try:
                f = codec.attitude_target_fields(cmd, self.thrust, int((now - self._t0) * 1000))
            except QuadMpcError as exc:
                self.get_logger().warn(f"command not sent: {exc}", throttle_duration_sec=1.0)
                return
            self.link.mav.set_attitude_target_send(
                f["time_boot_ms"], int(self.p["target_system"]), int(self.p["target_component"]),
                f["type_mask"], f["q"], f["body_roll_rate"], f["body_pitch_rate"],
                f["body_yaw_rate"], f["thrust"])
        timed_out = self.stream.state == TIMED_OUT
        if timed_out and not self._was_timed_out:
            ages = ", ".join(f"{k} {now - t:.2f} s ago" for k, (t, _) in sorted(self._parts.parts.items()))
            self.get_logger().warn(f"guidance silent > {self.stream.command_timeout:g} s: streaming "
                                   f"stopped, the autopilot's failsafe takes over (last {ages})")
        self._was_timed_out = timed_out

    def _on_mavlink(self, now: float, msg: Any) -> None:
        kind = msg.get_type()
        if msg.get_srcSystem() != int(self.p["target_system"]):
            return
        try:
            if kind == "HEARTBEAT" and msg.get_srcComponent() == int(self.p["target_component"]):
                self.monitor.heartbeat(now, self.link.mavutil.mode_string_v10(msg),
                                       codec.is_armed(msg.base_mode),
                                       codec.is_offboard(self.p["autopilot"], msg.custom_mode))
            elif kind == "ODOMETRY":
                self._publish_odom(codec.odometry_from_fields(msg.to_dict()))
            elif kind == "ATTITUDE_QUATERNION":
                self._attitude_msg = msg.to_dict()
            elif kind == "LOCAL_POSITION_NED" and self._attitude_msg is not None:
                self._publish_odom(codec.odometry_from_split(msg.to_dict(), self._attitude_msg))
            elif kind == "COMMAND_ACK":
                self.get_logger().info(f"COMMAND_ACK command {msg.command} result {msg.result}")
        except QuadMpcError as exc:
            self.get_logger().warn(f"{kind} dropped: {exc}", throttle_duration_sec=1.0)

    def _publish_odom(self, s: codec.OdometrySample) -> None:
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id, msg.child_frame_id = self.p["world_frame"], self.p["body_frame"]
        pp, o = msg.pose.pose.position, msg.pose.pose.orientation
        pp.x, pp.y, pp.z = s.position
        o.x, o.y, o.z, o.w = s.quaternion
        v, w = msg.twist.twist.linear, msg.twist.twist.angular
        v.x, v.y, v.z = s.v_body
        w.x, w.y, w.z = s.omega_body
        self.odom_pub.publish(msg)

    def _heartbeat(self) -> None:
        self.link.heartbeat()
        self._publish_diagnostics()

    def _on_request_offboard(self, request: Trigger.Request, response: Trigger.Response):
        if self.stream.state != "streaming":
            response.success = False
            response.message = f"not streaming setpoints ({self.stream.state}): the autopilot would refuse"
            return response
        command, params = codec.offboard_mode_command(self.p["autopilot"])
        self.link.mav.command_long_send(int(self.p["target_system"]), int(self.p["target_component"]),
                                        command, 0, *params)
        response.success, response.message = True, f"requested {self.p['autopilot']} offboard mode"
        self.get_logger().info(response.message)
        return response

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        ap = self.monitor.state(now)
        if not self.monitor.alive(now):
            level, text = DiagnosticStatus.ERROR, "no autopilot heartbeat"
        elif self.stream.state == TIMED_OUT:
            level, text = DiagnosticStatus.WARN, "guidance silent: not streaming (autopilot failsafe)"
        else:
            level, text = DiagnosticStatus.OK, self.stream.state
        values = {"stream": self.stream.state, "mode": ap.mode, "armed": ap.armed,
                  "offboard": ap.offboard, "heartbeat_age": round(ap.age, 3),
                  "sent": self.stream.sent, "timeouts": self.stream.timeouts,
                  "rejected_unsigned": self.link.rejected, "signed": self.link.signed}
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: mavlink", message=text,
                                  hardware_id=self.link.connection,
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    """Run the bridge until SIGINT / SIGTERM (nodes.process); bad parameters or no heartbeat:
    one error line, exit code 1."""
    exit_on_help(args, usage_from_doc(NODE_NAME, __doc__))
    return run_node(NodeProgram(MavlinkBridge, NODE_NAME, startup_errors=(QuadMpcError, ValueError),
                                error_line=lambda exc: f"error: {exc}", fatal=False, executor="single"),
                    args)


if __name__ == "__main__":
    sys.exit(main())
