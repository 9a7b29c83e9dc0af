# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The MPC's attitude and body-rate outputs for flight controllers (``publish_attitude``,
``publish_body_rate``; off by default: ``cmd/wrench`` is the command).

From the same solve as ``cmd/wrench`` and stamped with the odometry it answers
(core.control.setpoints, docs/flight-controllers.md):

- ``cmd/attitude`` (geometry_msgs/QuaternionStamped, ``world_frame``): the predicted attitude
  after one step, with the target's yaw; body FLU -> world ENU;
- ``cmd/body_rate`` (geometry_msgs/TwistStamped, ``body_frame``): angular = the predicted body
  rates after one step (rad/s, FLU), linear.z = the collective thrust U1 (N).

The thrust of the attitude setpoint is ``cmd/wrench``'s force.z (same stamp). An answer without
a plan (bad odometry: the hover command) gives a level attitude at the measured yaw, zero
rates and the command's thrust.
"""
from __future__ import annotations

import math
from typing import Any

from geometry_msgs.msg import QuaternionStamped, TwistStamped

from .. import names
from ..core.control.control_loop import StepResult
from ..core.control.setpoints import attitude_setpoint, body_rate_setpoint
from ..core.model import frames
from .lifecycle import ManagedEntities
from .qos import COMMAND_QOS


class SetpointOutputs:
    """The enabled outputs' lifecycle publishers (made in configure) and their messages."""

    def __init__(self, entities: ManagedEntities, attitude: bool, body_rate: bool,
                 world_frame: str, body_frame: str) -> None:
        pub = entities.lifecycle_publisher
        self._att = pub(QuaternionStamped, names.ATTITUDE, COMMAND_QOS) if attitude else None
        self._rate = pub(TwistStamped, names.BODY_RATE, COMMAND_QOS) if body_rate else None
        self._att_msg, self._rate_msg = QuaternionStamped(), TwistStamped()
        self._att_msg.header.frame_id, self._rate_msg.header.frame_id = world_frame, body_frame
        self.enabled = attitude or body_rate  # False: publish() sends nothing

    def publish(self, result: StepResult, stamp: Any, yaw: float) -> None:
        """The outputs of ``result`` stamped ``stamp``; ``yaw`` (rad): the measured heading,
        used when the answer has no plan (0 if not finite)."""
        if self._att is None and self._rate is None:
            return
        sol, thrust = result.solution, float(result.u[0])
        if sol is not None:
            target_yaw = float(result.target.target[3]) if result.target is not None else None
            quat = tuple(attitude_setpoint(sol, target_yaw).quaternion)
            rates = body_rate_setpoint(sol).rates
        else:
            level = (0.0, 0.0, yaw if math.isfinite(yaw) else 0.0)
            quat, rates = tuple(frames.euler_to_quaternion(level).tolist()), (0.0, 0.0, 0.0)
        if self._att is not None:
            m = self._att_msg
            m.header.stamp = stamp
            m.quaternion.x, m.quaternion.y, m.quaternion.z, m.quaternion.w = (float(v) for v in quat)
            self._att.publish(m)
        if self._rate is not None:
            r = self._rate_msg
            r.header.stamp = stamp
            r.twist.angular.x, r.twist.angular.y, r.twist.angular.z = (float(v) for v in rates)
            r.twist.linear.z = thrust
            self._rate.publish(r)
