# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``fala_tuner`` node (executable ``tuner_node``): FALA weight tuning with episodes flown through ROS.

The loop is the ROS-free :func:`quad_mpc_ros.core.tuning.loop.run_tuning` (the one ``quad-mpc tune``
runs), so the files are the same: ``history.csv``, ``probabilities.csv``, ``checkpoint.json``,
``learned_weights.yaml``, ``summary.json`` (metadata ``evaluator: ros``) and, with ``plots``
(default true), the same figures ``fig2_probabilities.png`` and ``cost_per_iteration.png``.
Only the evaluation of one weight set differs; it runs in a worker thread while the node spins:

1. set ``q_weights``, ``r_weights`` and ``target`` on the MPC (``<mpc_node>/set_parameters``);
2. call the plant's ``reset`` (std_srvs/Trigger): a lockstep plant restarts sim time at 0;
3. feed ``odom`` to :class:`~quad_mpc_ros.core.experiments.lockstep_episode.LockstepEpisodeMonitor` until
   Nt = ``episode_steps`` steps are summed (eq. 14) or the state diverged (the offline penalty).

A service that does not answer within ``service_timeout`` s, an episode not complete within
``episode_timeout`` wall s, or a missed step fails the attempt; after ``max_attempts`` the run
fails (exit 1 with ``shutdown_on_finish``; the checkpoint of the finished iterations stays
valid, ``resume: true`` continues it). The tuner needs a lockstep plant; give the plant
``max_steps`` = ``episode_steps`` so it pauses between episodes, and ``autostart`` false so it
flies nothing before the first ``reset`` (``quad-mpc bringup --tune`` sets both): the odometry of
an episode the plant flew on its own is stamped 0..Nt like the tuner's and can be counted as it.

Topics and services (relative): subscribes ``odom``; publishes ``fala/episode`` and
``fala/probabilities`` (transient-local; layouts in :mod:`.fala_messages`); offers ``fala/start``
(start, or continue after a stop) and ``fala/stop`` (end after the current batch of episodes,
through ``run_tuning``'s ``should_stop``: the files are completed, the learned set flown once for
``summary.json`` (``"stopped": true``), the weights applied).

At the end the weights chosen by ``apply_weights`` (best | learned | none) are set on the MPC;
with ``shutdown_on_finish`` the node then exits. SIGINT / SIGTERM abandon the current episode
and exit 0 with an INFO line; the checkpoint stays consistent. ``out_dir`` empty (the default):
``runs/tune_ros`` in the root namespace, ``runs/tune_ros/<ns>`` in a namespace. ``vehicles``
(namespaces relative to the tuner's, e.g. ``[uav1, uav2]``) fly ``batch`` (default: one per
vehicle) weight sets at once, as ``quad-mpc tune --batch K`` evaluates a batch of K: same
results. ``weight_units`` (the MPC's) and the vehicle model (``vehicle.*``, ``dt``, ``limits.*``
of a vehicle file, ``bringup --tune --vehicle F``) make learned_weights.yaml record the units and
physical weights as offline ``quad-mpc tune --vehicle F`` (:mod:`.tuner_vehicle`). The
parameters and their defaults are documented in ``config/tuner.yaml``.
"""
from __future__ import annotations

import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from .. import names
from ..core.experiments.episode import PAPER_STEPS
from ..core.tuning.fala import REINFORCEMENTS, FalaConfig
from ..core.tuning.warm_start import DEFAULT_SOFTENING, load_run_probabilities, soften
from ..core.tuning.loop import DEFAULT_MAX_ITERATIONS, IterationInfo, automaton_names, run_tuning
from ..core.control.weights import APPLY_CHOICES, choose_final_weights
from ..suite_plan import default_tune_out
from ..core.errors import ConfigError
from . import fala_messages, tuner_vehicle
from .parameters import NodeParameters, as_choice, as_float, as_float_list, as_int
from .process import NodeProgram, ProcessHooks, exit_logger, run_main
from .qos import LATCHED_QOS, MONITOR_QOS
from . import tuner_protocol
from .ros_episode import RosEpisodeEvaluator, run_outcome
from .vehicle_fleet import VehicleFleet

NODE_NAME = names.TUNER_NODE
EPISODE_FIELDS = fala_messages.EPISODE_FIELDS


class TunerNode(ProcessHooks, Node):
    """FALA tuner driving episodes through the plant and MPC nodes (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.parameters = NodeParameters(self)
        self._declare_run_parameters()
        self.config = self._declare_fala_config()
        mpc_node = self._declare_fleet_parameters()
        self.tuned_vehicle = tuner_vehicle.declare(self.parameters)  # weight units, model (--vehicle)
        protocol, safe = tuner_protocol.declare(self.parameters)

        self.done: Future | None = Future() if self.shutdown_on_finish else None
        self.state = "idle"  # idle | running | stopping | finished | stopped | failed
        self.summary: dict[str, Any] | None = None
        self._stop_requested = threading.Event()
        self._closing = threading.Event()
        self._thread: threading.Thread | None = None
        self._runs = 0
        self._names = automaton_names(self.config)
        self._evaluate = VehicleFleet([RosEpisodeEvaluator(
            self, mpc_node, self.episode_steps, self.target, self.service_timeout, self.episode_timeout,
            self.max_attempts, self._closing_down, vehicle, protocol, safe)
            for vehicle in (self.vehicles or [""])])
        self.protocol = protocol
        self._pool = ThreadPoolExecutor(self.batch, "episode") if self.batch > 1 else None
        self._episode_pub = self.create_publisher(Float64MultiArray, names.FALA_EPISODE, MONITOR_QOS)
        self._prob_pub = self.create_publisher(Float64MultiArray, names.FALA_PROBABILITIES, LATCHED_QOS)
        self.create_service(Trigger, names.FALA_START, self._on_start)
        self.create_service(Trigger, names.FALA_STOP, self._on_stop)
        self._log_configuration()
        if self.autostart:
            self._start()

    # -- parameters (declared in this order) ----------------------------------------------
    def _declare_run_parameters(self) -> None:
        """out_dir ... max_attempts: the run and each episode. Raises ConfigError."""
        d = self.parameters.declare
        self.out_dir = str(d("out_dir", "", "output directory ('': per namespace)")) \
            or default_tune_out(self.get_namespace())
        self.seed = as_int(d("seed", 0, "random seed"), "seed", 0)
        self.max_iterations = as_int(d("max_iterations", DEFAULT_MAX_ITERATIONS, "limit"), "max_iterations",
                                     0)
        self.episode_steps = as_int(d("episode_steps", PAPER_STEPS, "Nt"), "episode_steps", 1)
        self.target = as_float_list(d("target", [0.0, 0.0, 0.0], "target (m)"), "target", (3,))
        self.autostart = bool(d("autostart", True, "start tuning at once"))
        self.resume = bool(d("resume", False, "continue the run in out_dir"))
        self.overwrite = bool(d("overwrite", False, "start afresh over a run in out_dir"))
        self.plots = bool(d("plots", True, "write the figures of quad-mpc tune"))
        self.service_timeout = as_float(d("service_timeout", 5.0, "s"), "service_timeout", positive=True)
        self.episode_timeout = as_float(d("episode_timeout", 60.0, "wall s"), "episode_timeout",
                                        positive=True)
        self.max_attempts = as_int(d("max_attempts", 3, "attempts per episode"), "max_attempts", 1)
        self.init_from = str(d("init_from", "", "warm start: a run directory ('': uniform, eq. 13)"))
        self.init_softening = as_float(d("init_softening", DEFAULT_SOFTENING, "a: (1-a) p + a/|actions|"),
                                       "init_softening", non_negative=True)

    def _declare_fala_config(self) -> FalaConfig:
        """learning_rate ... reinforcement as a FalaConfig. Raises ConfigError."""
        d = self.parameters.declare
        try:
            return FalaConfig(
                learning_rate=as_float(d("learning_rate", 0.01, "lambda"), "learning_rate"),
                reward_bound=as_float(d("reward_bound", 20.0, "Rb"), "reward_bound"),
                convergence_threshold=as_float(d("convergence_threshold", 0.95, "p"),
                                               "convergence_threshold"),
                reinforcement=as_choice(d("reinforcement", "paper", "eq. 15 variant"), "reinforcement",
                                        REINFORCEMENTS),
            )
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    def _declare_fleet_parameters(self) -> str:
        """mpc_node ... batch: the vehicles flown and the end; returns the MPC node's name.
        Raises ConfigError."""
        d = self.parameters.declare
        mpc_node = str(d("mpc_node", names.MPC_NODE, "name of the MPC node"))
        self.apply_weights = as_choice(d("apply_weights", "best", "weights set at the end"), "apply_weights",
                                       APPLY_CHOICES)
        self.shutdown_on_finish = bool(d("shutdown_on_finish", False, "exit when finished"))
        self.vehicles = [str(v) for v in self.declare_parameter(
            "vehicles", Parameter.Type.STRING_ARRAY, ParameterDescriptor(read_only=True)).value or []]
        self.batch = as_int(d("batch", 0, "weight sets per update (0: one per vehicle)"), "batch", 0) \
            or max(1, len(self.vehicles))
        return mpc_node

    def _log_configuration(self) -> None:
        self.get_logger().info(
            f"FALA tuner: out_dir {self.out_dir}, seed {self.seed}, max {self.max_iterations} iterations "
            f"of {self.episode_steps} steps, batch {self.batch}, {self._evaluate.describe(self)}"
            + f"; episode reset {self.protocol.reset}"
            + ("" if self.autostart else "; waiting for fala/start"))

    # -- services ---------------------------------------------------------------
    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._thread is not None and self._thread.is_alive():
            response.success, response.message = False, f"already {self.state}"
            return response
        self._start()
        response.success, response.message = True, f"tuning started in {self.out_dir}" + (
            " (continuing)" if self._runs > 1 else "")
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._thread is None or not self._thread.is_alive():
            response.success, response.message = False, f"not running ({self.state})"
            return response
        self._stop_requested.set()
        self.state = "stopping"
        response.success, response.message = True, "stopping: finishing the files and applying the weights"
        return response

    def _start(self) -> None:
        self._stop_requested.clear()
        self._runs += 1
        self.state = "running"
        self._thread = threading.Thread(target=self._worker, args=(self.resume or self._runs > 1,),
                                        name="fala", daemon=True)
        self._thread.start()

    # -- the tuning loop (worker thread) ---------------------------------------------------
    def _run(self, resume: bool, max_iterations: int) -> dict[str, Any]:
        metadata: dict[str, Any] = {"evaluator": "ros", "steps": self.episode_steps,
                                    "target": self.target.tolist()}
        initial = None
        if self.init_from:  # warm start (core.tuning.warm_start); recorded, so a resume must match
            metadata.update(init_from=self.init_from, init_softening=self.init_softening)
            initial = soften(load_run_probabilities(self.init_from, self.config), self.init_softening)
        return run_tuning(
            self.out_dir, self.tuned_vehicle.evaluator(self._evaluate), seed=self.seed,
            max_iterations=max_iterations, config=self.config, resume=resume,
            overwrite=self.overwrite and not resume,
            metadata={**metadata, **self.tuned_vehicle.metadata()},
            on_iteration=self._on_iteration, should_stop=self._stop_requested.is_set,
            batch=self.batch, executor=self._pool, initial_probabilities=initial)

    def _worker(self, resume: bool) -> None:
        code, log = 0, lambda: exit_logger(self, NODE_NAME)
        try:
            self.summary = self._run(resume, self.max_iterations)
            if self.summary.get("stopped"):  # fala/stop: run_tuning ended between batches
                self.get_logger().info(f"stopped after {self.summary['iterations']} iterations; "
                                       "files completed")
            self._finish()
            self.state = "finished"
        except Exception as exc:  # every end is logged, none is silent
            self.state, code, line = run_outcome(exc, self._closing_down(), self.out_dir)
            (log().info if code == 0 else log().error)(line)
        if self.done is not None and not self._closing.is_set():
            self.done.set_result(code)

    def _closing_down(self) -> bool:
        """Abandon the episode in flight: node shutdown (fala/stop waits for the batch)."""
        return self._closing.is_set() or not self.context.ok()

    # -- publishing and the end --------------------------------------------------------------
    def _on_iteration(self, info: IterationInfo) -> None:
        values, q, r = fala_messages.episode_values(info)
        reason = self._evaluate.abort_reason(q, r)
        excess = self._evaluate.abort_excess(q, r)
        values += [float(reason is not None), float(self._evaluate.abort_count), excess]
        if reason is not None:
            self.get_logger().warn(f"iteration {int(values[0])}: episode aborted ({reason}), cost "
                                   f"{values[1]:g}, worst excess {excess:.1%} until recovered")
        self._episode_pub.publish(fala_messages.episode_message(values, q, r, self._names))
        self._prob_pub.publish(fala_messages.probabilities_message(info.fala.probabilities))
        self.get_logger().info(f"iteration {int(values[0])}: cost {values[1]:.6g}, best {values[7]:.6g}, "
                               f"min max-p {values[4]:.3f}", throttle_duration_sec=5.0)

    def _finish(self) -> None:
        """Log the summary, write the figures, apply the final weights."""
        self.get_logger().info(self._evaluate.finished_line(self.summary or {}, self.out_dir, self.vehicles))
        if self.plots:
            from ..plotting.tuning import plot_run_figures

            plot_run_figures(self.out_dir)
        self._evaluate.apply_final_weights(self.final_weights(), self.apply_weights, self.get_logger())

    def final_weights(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The weights ``apply_weights`` selects from the summary (None for ``none``)."""
        return None if self.summary is None else choose_final_weights(self.summary, self.apply_weights)

    def exit_code(self) -> int | None:
        """The worker's exit code once it finished with ``shutdown_on_finish``, else None."""
        return int(self.done.result() or 0) if self.done is not None and self.done.done() else None

    def close(self) -> None:
        """Abandon the current episode and wait for the worker (the checkpoint stays valid)."""
        self._closing.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)


def main(args: list[str] | None = None) -> int:
    """Run the tuner until finished (``shutdown_on_finish``) or SIGINT / SIGTERM."""
    return run_main(NodeProgram(TunerNode, NODE_NAME), args, __doc__, "tuner_node")


if __name__ == "__main__":
    sys.exit(main())
