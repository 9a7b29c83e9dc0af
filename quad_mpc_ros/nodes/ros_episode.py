# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""One tuning episode flown through ROS: the tuner's evaluator ``(q, r) -> cost`` (eq. 14).

:class:`RosEpisodeEvaluator` is the ROS counterpart of ``core.tuning.EpisodeEvaluator``: it sets
``q_weights``, ``r_weights`` and ``target`` on the MPC (``<mpc_node>/set_parameters``), calls the
plant's ``reset`` (a lockstep plant restarts sim time at 0) and feeds the odometry that follows
to :class:`~quad_mpc_ros.core.experiments.lockstep_episode.LockstepEpisodeMonitor` until Nt steps are summed
or the state diverged. It runs in a worker thread while the node spins (the subscription
callback feeds the monitor under a lock).

A service that is not there or does not answer within ``service_timeout`` s, an episode not
complete within ``episode_timeout`` wall s, or a missed step fails the attempt (logged); after
``max_attempts`` :class:`EvaluationFailed` is raised. A weight set the MPC rejects raises
WeightsError (a ValueError). ``stopping()`` true abandons the episode at once (:class:`TuningStopped`).

Several simulated vehicles (``vehicle`` = a namespace relative to the tuner's: its ``odom``,
``reset`` and MPC are ``<vehicle>/odom`` ...) fly a batch's episodes at once through
:class:`VehicleFleet`, one episode per vehicle at a time.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.client import Client
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.event_handler import SubscriptionEventCallbacks
from std_srvs.srv import Trigger

from .. import names
from ..core.errors import WeightsError
from ..core.experiments.episode_protocol import (
    ABORTED, DONE, READY, RECOVERED, RETURNING, EpisodeProtocol, FlyBackEpisode, diagnose_episode,
    expected_states,
)
from ..core.experiments.lockstep_episode import LockstepEpisodeMonitor
from ..core.tuning.loop import checkpoint_iterations
from . import service_call
from .conversions import odometry_to_state, stamp_to_ns
from .qos import INPUT_QOS, TUNER_ODOM_QOS


class TuningStopped(Exception):
    """The current evaluation was abandoned (fala/stop or node shutdown)."""


class EvaluationFailed(RuntimeError):
    """An episode could not be flown (service time-out, missing odometry...)."""


class VehicleNotRecovered(EvaluationFailed):
    """After an abort the safe weights did not bring the vehicle back: the run ends (no retry)."""


def run_outcome(exc: Exception, interrupted: bool, out_dir: str) -> tuple[str, int, str]:
    """How a tuning run in ``out_dir`` that raised ``exc`` ended: (state, exit code, log line).

    TuningStopped, or any error while ``interrupted`` (node closing: Ctrl-C / SIGTERM took
    rclpy's context down), is ``stopped`` (code 0; the line gives the checkpoint's iterations);
    anything else ``failed`` (code 1; the type is named unless it is an expected error).
    """
    if isinstance(exc, TuningStopped) or interrupted:
        return "stopped", 0, (f"tuning interrupted; checkpoint in {out_dir} holds "
                              f"{checkpoint_iterations(out_dir)} iterations (resume: true continues)")
    expected = isinstance(exc, (EvaluationFailed, ValueError, OSError))
    return "failed", 1, f"tuning failed: {exc if expected else f'{type(exc).__name__}: {exc}'}"


class RosEpisodeEvaluator:
    """``(q (12,), r (4,)) -> eq. 14 cost`` of an episode flown by the plant and MPC nodes."""

    def __init__(self, node: Node, mpc_node: str, steps: int, target: np.ndarray, service_timeout: float,
                 episode_timeout: float, max_attempts: int, stopping: Callable[[], bool],
                 vehicle: str = "", protocol: EpisodeProtocol | None = None,
                 safe_weights: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.node, self.steps, self.target = node, steps, np.asarray(target, dtype=float)
        pre = vehicle.strip("/") + "/" if vehicle.strip("/") else ""
        self.service_timeout, self.episode_timeout = service_timeout, episode_timeout
        self.max_attempts, self.stopping = max_attempts, stopping
        self.protocol = protocol or EpisodeProtocol()
        self.wall_times: list[float] = []
        self._episode = LockstepEpisodeMonitor(steps, self.target)
        self._fly: FlyBackEpisode | None = None
        self._cond = threading.Condition()
        self.received = 0  # odometry messages since the last reset / fly-back start
        self._gen0 = 0  # the lockstep monitor's generation before the last reset
        self.incompatible_qos = 0
        self.aborts: dict[tuple[float, ...], str] = {}  # weights -> breach reason
        self.abort_excess: dict[tuple[float, ...], float] = {}  # weights -> worst excess (0.1: 10 %)
        self.abort_total = 0
        self.flown: list[dict[str, Any]] = []  # fly-back episodes: start state, cost, reason
        self._configured_safe = safe_weights
        self._best: tuple[float, np.ndarray, np.ndarray] | None = None
        events = SubscriptionEventCallbacks(incompatible_qos=self._on_incompatible_qos)
        node.create_subscription(Odometry, pre + names.ODOM, self._on_odom, TUNER_ODOM_QOS,
                                 event_callbacks=events)
        self.param_client = node.create_client(SetParameters, f"{pre}{mpc_node}/set_parameters")
        self.get_param_client = node.create_client(GetParameters, f"{pre}{mpc_node}/get_parameters")
        self.reset_client = node.create_client(Trigger, pre + names.RESET)
        self.setpoint_pub = node.create_publisher(PoseStamped, pre + names.SETPOINT, INPUT_QOS)

    def _on_incompatible_qos(self, event: Any) -> None:
        with self._cond:
            self.incompatible_qos += 1
        self.node.get_logger().error(
            f"odometry QoS incompatible with the publisher's (policy {event.last_policy_kind}): the tuner "
            "receives nothing from it", throttle_duration_sec=5.0)

    def _on_odom(self, msg: Odometry) -> None:
        try:
            state = odometry_to_state(msg)
        except ValueError:
            state = None  # unusable odometry: the episode diverged
        with self._cond:
            self.received += 1
            if self._fly is not None:
                self._fly.feed(stamp_to_ns(msg.header.stamp), state)
            else:
                self._episode.feed(stamp_to_ns(msg.header.stamp), state)
            self._cond.notify_all()

    def __call__(self, q: np.ndarray, r: np.ndarray) -> float:
        """Episode cost of (q, r), with retries (module docstring)."""
        last: Exception | None = None
        for attempt in range(1, self.max_attempts + 1):
            if self.stopping():
                raise TuningStopped()
            try:
                t0 = time.perf_counter()
                if self.protocol.reset == "fly_back":  # the candidate flies from the start only
                    cost = self._fly_back(q, r)
                else:
                    self.set_mpc_parameters(q, r)
                    cost = self._fly_episode()
                self.wall_times.append(time.perf_counter() - t0)
                return cost
            except VehicleNotRecovered:
                raise
            except EvaluationFailed as exc:
                last = exc
                self.node.get_logger().warn(f"episode attempt {attempt}/{self.max_attempts} failed: {exc}")
        raise EvaluationFailed(f"no episode after {self.max_attempts} attempts (last: {last})")

    def _call(self, client: Client, request: Any, what: str) -> Any:
        try:
            return service_call.call(self.node, client, request, what, self.service_timeout, self.stopping)
        except service_call.CallAbandoned:
            raise TuningStopped() from None
        except service_call.ServiceUnavailable as exc:
            raise EvaluationFailed(str(exc)) from None

    def set_mpc_parameters(self, q: np.ndarray, r: np.ndarray, target: bool = True) -> None:
        """Set the weights (and the target, unless ``target`` is False) on the MPC.

        Raises WeightsError (a ValueError) if the MPC rejects them, EvaluationFailed if it does not answer."""
        values = {"q_weights": q, "r_weights": r}
        if target:
            values["target"] = np.append(self.target, 0.0)
        params = [Parameter(k, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in v]) for k, v in values.items()]
        req = SetParameters.Request(parameters=[p.to_parameter_msg() for p in params])
        res = self._call(self.param_client, req, "MPC set_parameters")
        answers = zip(params, res.results, strict=False)  # a short answer is reported below
        bad = [f"{p.name}: {r_.reason}" for p, r_ in answers if not r_.successful]
        if bad or len(res.results) != len(params):
            raise WeightsError(f"the MPC rejected the weights q={list(q)}, r={list(r)}: {bad}")

    def _fly_episode(self) -> float:
        ep = self._episode
        with self._cond:
            gen0 = self._gen0 = ep.generation
            self.received = 0
        res = self._call(self.reset_client, Trigger.Request(), "plant reset")
        if not res.success:
            raise EvaluationFailed(f"plant reset refused: {res.message}")
        deadline = time.monotonic() + self.episode_timeout
        with self._cond:
            while not (ep.generation > gen0 and ep.done):
                self._check_time(deadline)
                self._cond.wait(0.1)
            if ep.gap:
                raise EvaluationFailed(
                    "odometry of the episode incomplete (a step was missed, or the stamps are not k * dt "
                    f"after 0: an episode has {expected_states(self.steps)})")
            return ep.cost()

    def _check_time(self, deadline: float) -> None:
        """Raise TuningStopped when stopping, EvaluationFailed naming the cause past ``deadline``
        (wall s: a guard only; the episode's times are its stamps). Called under the lock."""
        if self.stopping():
            raise TuningStopped()
        if time.monotonic() <= deadline:
            return
        if self._fly is not None:
            f = self._fly
            why = (f"not settled at the start {list(self.protocol.start)} (phase {f.phase})"
                   if f.phase == RETURNING and f.received else diagnose_episode(
                       self.steps, f.received, self.incompatible_qos, True, f.states, f.backwards))
        else:
            ep = self._episode
            zero = ep.generation > self._gen0
            why = diagnose_episode(self.steps, self.received, self.incompatible_qos, zero,
                                   ep.count + 1 if zero else 0)
        raise EvaluationFailed(f"episode not complete within {self.episode_timeout} s: {why}")

    # -- fly_back ----------------------------------------------------------------------------
    def safe_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """The weights the vehicle flies back with: the configured ones, else the best episode's
        so far, else the MPC's weights when first asked (its weights file's)."""
        if self._configured_safe is not None:
            return self._configured_safe
        if self._best is not None:
            return self._best[1], self._best[2]
        req = GetParameters.Request(names=["q_weights", "r_weights"])
        res = self._call(self.get_param_client, req, "MPC get_parameters")
        q, r = (np.asarray(v.double_array_value, float) for v in res.values)
        self._configured_safe = (q, r)
        return q, r

    def publish_setpoint(self, position: np.ndarray) -> None:
        """A setpoint (world frame, zero quaternion: keep yaw) on the MPC's ``setpoint`` topic."""
        msg = PoseStamped()
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position[:3])
        msg.pose.orientation.w = 0.0
        self.setpoint_pub.publish(msg)

    def _wait_phase(self, fly: FlyBackEpisode, phases: tuple[str, ...], goal: np.ndarray) -> None:
        """Wait (re-publishing ``goal`` about every 0.5 s) until ``fly`` is in one of ``phases``."""
        deadline, again = time.monotonic() + self.episode_timeout, 0.0
        while True:
            if time.monotonic() > again:
                self.publish_setpoint(goal)
                again = time.monotonic() + 0.5
            with self._cond:
                if fly.phase in phases:
                    return
                self._check_time(deadline)
                self._cond.wait(0.1)

    def _fly_back(self, q: np.ndarray, r: np.ndarray) -> float:
        """One ``fly_back`` episode (core.experiments.episode_protocol.FlyBackEpisode)."""
        start = np.asarray(self.protocol.start, float)
        self.set_mpc_parameters(*self.safe_weights(), target=False)
        fly = self.protocol.fly_back(self.steps, self.target)
        with self._cond:
            self._fly = fly
        try:
            self._wait_phase(fly, (READY,), start)
            self.set_mpc_parameters(q, r, target=False)
            self.publish_setpoint(self.target)
            with self._cond:
                fly.begin()
            self._wait_phase(fly, (DONE, ABORTED), self.target)
            if fly.phase == ABORTED:  # the safe weights and the start at once, fed until recovered
                self.node.get_logger().warn(f"episode aborted ({fly.reason}); flying back")
                self.set_mpc_parameters(*self.safe_weights(), target=False)
                self._recover(fly, start)
        finally:
            with self._cond:
                self._fly = None
        cost = fly.cost()
        dp, dv = fly.start_offset()
        self.node.get_logger().info(
            f"fly_back episode: start {dp:.4f} m / {dv:.4f} m/s off, cost {cost:.6g}" + (
                f", aborted at excess {fly.abort_excess():.4f}, worst excess {fly.worst_excess():.4f} "
                f"until recovered ({fly.reason})" if fly.reason else ""))
        self.flown.append({"start": None if fly.start_state is None else fly.start_state.tolist(),
                           "cost": cost, "reason": fly.reason, "worst_excess": fly.worst_excess()})
        key = weights_key(q, r)
        if fly.reason is not None:
            self.aborts[key], self.abort_excess[key] = str(fly.reason), fly.worst_excess()
            self.abort_total += 1
            return cost
        self.aborts.pop(key, None)  # a set flown again: its latest episode counts
        self.abort_excess.pop(key, None)
        if self._best is None or cost < self._best[0]:
            self._best = (cost, np.asarray(q, float).copy(), np.asarray(r, float).copy())
        return cost

    def _recover(self, fly: FlyBackEpisode, start: np.ndarray) -> None:
        """Wait until the aborted ``fly`` settled at ``start`` again (else VehicleNotRecovered)."""
        try:
            self._wait_phase(fly, (RECOVERED,), start)
        except EvaluationFailed:
            raise VehicleNotRecovered(f"the safe weights did not bring the vehicle back to {start.tolist()} "
                                      f"within {self.episode_timeout} s after the abort ({fly.reason}; worst "
                                      f"excess {fly.worst_excess():.1%}): the run ends") from None


def weights_key(q: np.ndarray, r: np.ndarray) -> tuple[float, ...]:
    """A hashable key of a weight set (q (12,), r (4,))."""
    return tuple(float(v) for v in np.concatenate([np.ravel(q), np.ravel(r)]))
