# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Several vehicles tuned as one: the tuner's evaluator over one :class:`RosEpisodeEvaluator`
per vehicle (the episode cost is their mean), its reporting and the final weights."""
from __future__ import annotations

import queue
from typing import Any

import numpy as np
from rclpy.node import Node

from . import service_call
from .ros_episode import EvaluationFailed, RosEpisodeEvaluator, weights_key


class VehicleFleet:
    """One evaluator ``(q, r) -> cost`` over several vehicles: each call flies on a free one.

    Thread-safe: called from up to ``len(evaluators)`` threads at once (a batch), each call
    takes a vehicle, flies its episode and gives the vehicle back."""

    def __init__(self, evaluators: list[RosEpisodeEvaluator]) -> None:
        self.evaluators = list(evaluators)
        self._free: queue.Queue = queue.Queue()
        for e in self.evaluators:
            self._free.put(e)

    def describe(self, node: Node) -> str:
        """``MPC <services>, plant <services>``: what the fleet calls, as resolved for ``node``."""
        sn = service_call.service_name
        return (f"MPC {', '.join(sn(node, e.param_client) for e in self.evaluators)}, plant "
                f"{', '.join(sn(node, e.reset_client) for e in self.evaluators)}")

    @property
    def wall_times(self) -> list[float]:
        """Wall s of every episode flown, all vehicles."""
        return [t for e in self.evaluators for t in e.wall_times]

    def __call__(self, q: np.ndarray, r: np.ndarray) -> float:
        vehicle = self._free.get()
        try:
            return vehicle(q, r)
        finally:
            self._free.put(vehicle)

    def abort_reason(self, q: np.ndarray, r: np.ndarray) -> str | None:
        """Why the episode of (q, r) was aborted (safety envelope), or None."""
        key = weights_key(q, r)
        return next((e.aborts[key] for e in self.evaluators if key in e.aborts), None)

    def abort_excess(self, q: np.ndarray, r: np.ndarray) -> float:
        """The worst relative excess over the envelope of the aborted episode of (q, r) until
        the vehicle recovered (0.1 = 10 %; 0 if not aborted)."""
        key = weights_key(q, r)
        return next((e.abort_excess[key] for e in self.evaluators if key in e.abort_excess), 0.0)

    @property
    def abort_count(self) -> int:
        """Aborted episodes so far, all vehicles."""
        return sum(e.abort_total for e in self.evaluators)

    def set_mpc_parameters(self, q: np.ndarray, r: np.ndarray, target: bool = True) -> None:
        """Set the weights on every vehicle's MPC."""
        for e in self.evaluators:
            e.set_mpc_parameters(q, r, target)

    def finished_line(self, summary: dict[str, Any], out_dir: str, vehicles: list[str]) -> str:
        """The end-of-run log line: iterations, costs, wall s per episode (episodes per vehicle)."""
        s, times = summary, self.wall_times
        per = sum(times) / len(times) if times else float("nan")
        per_vehicle = zip(vehicles, self.evaluators, strict=False)
        return (
            f"tuning finished: {s.get('iterations')} iterations, converged {s.get('converged')}, best "
            f"cost {s.get('best_cost')}, learned cost {s.get('learned_cost')}, {per:.3f} s per episode "
            f"through ROS; files in {out_dir}" + ("; episodes per vehicle: " + ", ".join(
                f"{v} {len(e.wall_times)}" for v, e in per_vehicle) if vehicles else ""))

    def apply_final_weights(self, weights: tuple[np.ndarray, np.ndarray] | None, label: str,
                            logger: Any) -> None:
        """Set the final ``weights`` (None: nothing) on every MPC; log the result or the failure."""
        if weights is None:
            return
        try:
            self.set_mpc_parameters(*weights, target=False)
        except EvaluationFailed as exc:
            logger.error(f"could not apply the final weights to the MPC: {exc}")
            return
        logger.info(f"applied {label} weights q={weights[0].tolist()}, r={weights[1].tolist()}")
