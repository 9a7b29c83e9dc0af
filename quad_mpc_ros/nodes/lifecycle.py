# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The rclpy lifecycle idiom of the managed nodes (``mpc_node``, ``plant_node``).

A managed node creates its topics and timers in ``on_configure`` through
:class:`ManagedEntities` and destroys them in ``on_cleanup`` / ``on_shutdown``. Data topics are
lifecycle publishers: rclpy enables them in ``on_activate`` and disables them in
``on_deactivate`` (the node's transition callbacks call ``super()``), and a publish while
inactive is dropped. Whether the node is active is read from such a publisher
(``is_activated``), never kept in a flag of the node's own. ``/diagnostics`` is a plain
publisher: an inactive node still reports that it is inactive.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecyclePublisher
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from .diagnostics import Liveness
from .qos import qos_overrides


def steady_clock() -> Clock:
    """A monotonic wall clock for timeouts that must run even when simulated time stands still."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def publish_live(node: LifecycleNode, publisher: Publisher, msg: Any) -> bool:
    """``publisher.publish(msg)``; False instead of an exception when the context has just
    shut down (a signal arriving while a callback runs: the events executor would log the
    failed publish with its traceback). Other failures are raised."""
    try:
        publisher.publish(msg)
    except Exception:  # rclpy raises RCLError / RuntimeError variants here
        if node.context.ok():
            raise
        return False
    return True


class ManagedEntities:
    """The publishers, subscriptions and timers one configuration of ``node`` created.

    All take the QoS overrides of config/qos_overrides.yaml (:func:`.qos.qos_overrides`);
    callbacks of subscriptions and timers mark ``liveness`` (unless ``live=False``); timers
    run on a steady clock. :meth:`destroy` removes everything (cleanup); it is idempotent.
    """

    def __init__(self, node: LifecycleNode, liveness: Liveness) -> None:
        self.node = node
        self.liveness = liveness
        self._entities: list[Publisher | Subscription | Timer] = []

    def __len__(self) -> int:
        return len(self._entities)

    def lifecycle_publisher(self, msg_type: Any, topic: str, qos: QoSProfile) -> LifecyclePublisher:
        """A publisher that publishes only while the node is active."""
        pub = self.node.create_lifecycle_publisher(msg_type, topic, qos,
                                                   qos_overriding_options=qos_overrides())
        self._entities.append(pub)
        return pub

    def publisher(self, msg_type: Any, topic: str, qos: QoSProfile) -> Publisher:
        """A publisher that publishes in every state (``/diagnostics``)."""
        pub = self.node.create_publisher(msg_type, topic, qos, qos_overriding_options=qos_overrides())
        self._entities.append(pub)
        return pub

    def subscription(self, msg_type: Any, topic: str, callback: Callable[[Any], None],
                     qos: QoSProfile, raw: bool = False) -> Subscription:
        """A subscription whose callback marks the liveness; ``raw``: it gets the serialised
        bytes (no message built)."""
        sub = self.node.create_subscription(msg_type, topic, self.liveness.wrap(callback), qos,
                                            qos_overriding_options=qos_overrides(), raw=raw)
        self._entities.append(sub)
        return sub

    def timer(self, period_s: float, callback: Callable[[], None], live: bool = True) -> Timer:
        """A timer of ``period_s`` wall s (steady clock); ``live``: its callback marks the
        liveness (False for the timer that reports it)."""
        timer = self.node.create_timer(period_s, self.liveness.wrap(callback) if live else callback,
                                       clock=steady_clock())
        self._entities.append(timer)
        return timer

    def destroy(self) -> None:
        """Destroy every entity created so far (publishers, subscriptions, timers)."""
        node = self.node
        for e in reversed(self._entities):
            if isinstance(e, Timer):
                node.destroy_timer(e)
            elif isinstance(e, Subscription):
                node.destroy_subscription(e)
            elif isinstance(e, LifecyclePublisher):
                node.destroy_lifecycle_publisher(e)
            else:
                node.destroy_publisher(e)
        self._entities = []
