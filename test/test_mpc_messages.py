# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""nodes.mpc_messages.publish_optional: each optional message is built and published only when
its publish_* flag is set and its topic has a subscriber (fake publishers, a real MPC step)."""
from __future__ import annotations

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Path
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from quad_mpc_ros.core.control.control_loop import GuidanceLoop
from quad_mpc_ros.core.experiments.episode import PAPER_START, hover_state
from quad_mpc_ros.core.control.guidance import SetpointTarget
from quad_mpc_ros.core.control.mpc import MPC
from quad_mpc_ros.core.model.params import QuadParams
from quad_mpc_ros.nodes import conversions, mpc_messages

KEYS = ("disturbance", "perturbation", "path", "markers")


class _Pub:
    def __init__(self, subscribers: int) -> None:
        self.subscribers, self.sent = subscribers, []

    def get_subscription_count(self) -> int:
        return self.subscribers

    def publish(self, msg) -> None:
        self.sent.append(msg)


def test_only_enabled_and_subscribed_messages_are_built():
    params = QuadParams()
    loop = GuidanceLoop(MPC(params), SetpointTarget(20.0))
    result = loop.step(hover_state(PAPER_START), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0)
    path = mpc_messages.PathBuilder("world", conversions.seconds_to_ns(params.dt))
    stamp = conversions.ns_to_stamp(0)
    pubs = {k: _Pub(1) for k in KEYS}
    mpc_messages.publish_optional(pubs, dict.fromkeys(KEYS, True), result, result.solution, path,
                                  "world", lambda: stamp, 0)
    types = {k: type(p.sent[0]) for k, p in pubs.items()}
    assert types == {"disturbance": Vector3Stamped, "perturbation": Float64MultiArray, "path": Path,
                     "markers": MarkerArray}
    quiet = {k: _Pub(0 if k == "path" else 1) for k in KEYS}  # nobody listens to the path
    enabled = {**dict.fromkeys(KEYS, True), "markers": False}
    mpc_messages.publish_optional(quiet, enabled, result, result.solution, path, "world", lambda: stamp, 0)
    assert [k for k, p in quiet.items() if p.sent] == ["disturbance", "perturbation"]
