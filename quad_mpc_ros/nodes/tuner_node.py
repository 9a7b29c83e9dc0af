"""``fala_tuner`` node (executable ``tuner_node``): FALA weight tuning with episodes flown through ROS.

The loop is the ROS-free :func:`quad_mpc_ros.core.tuning.run_tuning` (the one ``quad-mpc tune``
runs), so the files are the same: ``history.csv``, ``probabilities.csv``, ``checkpoint.json``,
``learned_weights.yaml``, ``summary.json`` in ``out_dir`` (metadata ``evaluator: ros``). Only the
evaluation of one weight set differs; it runs in a worker thread while the node spins:

1. set ``q_weights``, ``r_weights`` and ``target`` on the MPC through its ``set_parameters``
   service (rcl_interfaces/srv/SetParameters, at ``<mpc_node>/set_parameters``, relative);
2. call the plant's ``reset`` (std_srvs/Trigger): a lockstep plant restarts sim time at 0;
3. accumulate e^2 = ||position - target||^2 over the next ``episode_steps`` odometry messages
   after the one stamped 0 (t = 1..Nt, eq. 14; duplicates of a stamp, i.e. lockstep retries,
   count once; a missing step, seen as stamps that are not k times the first, fails the
   attempt). An episode that diverges (non-finite or unusable odometry, position error
   beyond 50 m, |roll| or |pitch| beyond pi/2, an Euler rate beyond 50 rad/s: the bounds of
   :class:`~quad_mpc_ros.core.episode.DivergenceBounds`) ends at once with the same penalty
   as offline (Nt * 50^2).

A service that is not available or does not answer within ``service_timeout`` s, or an episode
not complete within ``episode_timeout`` wall s, is logged and the evaluation retried, up to
``max_attempts`` times; then the run fails (logged; the checkpoint of the finished iterations
stays valid, ``resume: true`` continues it). A weight set the MPC rejects also fails the run.
The tuner needs a lockstep plant: the episode start is recognised by sim time going back to 0.
For speed give the plant ``max_steps`` = ``episode_steps``, so it pauses between episodes
(``quad-mpc bringup --tune`` does).

Topics and services (relative):

- subscribes ``odom``;
- publishes ``fala/episode`` (std_msgs/Float64MultiArray, one per iteration, 1-D with the
  fields, in order, named in ``layout.dim[0].label``: iteration, cost, rc, reward,
  min_max_prob, j_min, j_mean, best_cost, then the 16 sampled weights q_x..q_psid, r_u1..r_u4)
  and ``fala/probabilities`` (std_msgs/Float64MultiArray (16, 10), dims ``automaton`` and
  ``action``, the action probabilities after the update; transient-local, so a late subscriber
  gets the latest);
- offers ``fala/start`` (start a run, or continue the same one after a stop) and ``fala/stop``
  (end the run after the current episode is abandoned: the files are completed, the learned
  weight set is flown once for ``summary.json``, and the weights are applied) (std_srvs/Trigger).

On finishing (converged, ``max_iterations``, or stopped) the weights chosen by
``apply_weights`` are set on the MPC: ``best`` (default: the lower-cost of the best sampled set
and the learned, most probable set), ``learned``, or ``none``. With ``shutdown_on_finish`` the
node then exits (code 0, or 1 if the run failed). SIGINT / SIGTERM abandon the current episode
and exit; the checkpoint stays consistent.

Parameters (read-only): ``out_dir`` (runs/tune_ros), ``seed`` (0), ``max_iterations`` (20000),
``episode_steps`` (150), ``target`` ([0, 0, 0] m), ``autostart`` (true), ``resume`` (false),
``overwrite`` (false), ``service_timeout`` (5 s), ``episode_timeout`` (60 s), ``max_attempts``
(3), ``reinforcement`` (paper|spec), ``learning_rate`` (0.01), ``reward_bound`` (20),
``convergence_threshold`` (0.95), ``mpc_node`` (mpc_guidance), ``apply_weights``
(best|learned|none), ``shutdown_on_finish`` (false).
"""
from __future__ import annotations

import array
import math
import sys
import threading
import time
from typing import Any, Callable

import numpy as np
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from ..core.episode import DivergenceBounds
from ..core.fala import FalaConfig
from ..core.tuning import DEFAULT_MAX_ITERATIONS, IterationInfo, automaton_names, run_tuning
from . import common
from .common import DEEP_QOS, LATCHED_QOS, MONITOR_QOS

NODE_NAME = "fala_tuner"
EPISODE_FIELDS = ["iteration", "cost", "rc", "reward", "min_max_prob", "j_min", "j_mean", "best_cost"]
APPLY_CHOICES = ("best", "learned", "none")


class TuningStopped(Exception):
    """The current evaluation was abandoned (fala/stop or node shutdown)."""


class EvaluationFailed(RuntimeError):
    """One attempt at an episode failed (service time-out, missing odometry...)."""


class EpisodeAccumulator:
    """e^2 over the odometry of one lockstep episode, fed from the subscription callback.

    An odometry message stamped 0, or stamped earlier than the previous one, starts a new
    *generation* (episode). Within it, each new stamp adds e^2 until ``steps`` were summed or the
    state diverged. Thread-safe (the worker thread waits on it).
    """

    def __init__(self, steps: int, target: np.ndarray, bounds: DivergenceBounds = DivergenceBounds()) -> None:
        self.steps = steps
        self.target = np.asarray(target, dtype=float)
        self.bounds = bounds
        self.generation = 0
        self.count = 0
        self.total = 0.0
        self.diverged = False
        self.gap = False  # a step was missed (stamps not consecutive multiples of the first)
        self._step_ns: int | None = None
        self._last_ns: int | None = None
        self._cond = threading.Condition()

    @property
    def done(self) -> bool:
        """True once the current generation has ``steps`` terms or diverged."""
        return self.diverged or self.count >= self.steps

    def cost(self) -> float:
        """eq. 14 cost of the current generation, or the divergence penalty."""
        return self.bounds.penalty(self.steps) if self.diverged else self.total

    def feed(self, msg: Odometry) -> None:
        """Add one odometry message (subscription callback)."""
        ns = common.stamp_to_ns(msg.header.stamp)
        with self._cond:
            if ns == 0 or (self._last_ns is not None and ns < self._last_ns):
                self.generation += 1
                self.count, self.total, self.diverged, self.gap = 0, 0.0, False, ns != 0
                self._step_ns = None
            elif ns != self._last_ns and not self.done:
                if self.count == 0:
                    self._step_ns = ns if self._last_ns == 0 else None
                if self._step_ns is None or ns != (self.count + 1) * self._step_ns:
                    self.gap = True
                self.count += 1
                try:
                    x = common.odometry_to_state(msg)
                except ValueError:
                    self.diverged = True
                else:
                    e2 = float(np.sum((x[0:3] - self.target[0:3]) ** 2))
                    self.total += e2
                    if self.bounds.exceeded(x, self.target, math.sqrt(e2)):
                        self.diverged = True
            self._last_ns = ns
            self._cond.notify_all()

    def wait(self, predicate: Callable[[], bool], timeout: float, stop: Callable[[], bool]) -> bool:
        """Wait until ``predicate()`` (under the lock) or ``timeout`` s; TuningStopped on stop."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not predicate():
                if stop():
                    raise TuningStopped()
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.1))
            return True


class TunerNode(Node):
    """FALA tuner driving episodes through the plant and MPC nodes (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        d = common.declare
        self.out_dir = str(d(self, "out_dir", "runs/tune_ros", "output directory"))
        if not self.out_dir:
            raise common.ConfigError("parameter 'out_dir' must not be empty")
        self.seed = common.as_int(d(self, "seed", 0, "random seed"), "seed", 0)
        self.max_iterations = common.as_int(
            d(self, "max_iterations", DEFAULT_MAX_ITERATIONS, "iteration limit"), "max_iterations", 0
        )
        self.episode_steps = common.as_int(d(self, "episode_steps", 150, "Nt"), "episode_steps", 1)
        self.target = common.as_float_list(d(self, "target", [0.0, 0.0, 0.0], "target (m)"), "target", (3,))
        self.autostart = bool(d(self, "autostart", True, "start tuning at once"))
        self.resume = bool(d(self, "resume", False, "continue the run in out_dir"))
        self.overwrite = bool(d(self, "overwrite", False, "start afresh over a run in out_dir"))
        self.service_timeout = common.as_float(
            d(self, "service_timeout", 5.0, "s per service call"), "service_timeout", positive=True
        )
        self.episode_timeout = common.as_float(
            d(self, "episode_timeout", 60.0, "wall s per episode"), "episode_timeout", positive=True
        )
        self.max_attempts = common.as_int(
            d(self, "max_attempts", 3, "attempts per episode"), "max_attempts", 1
        )
        try:
            self.config = FalaConfig(
                learning_rate=common.as_float(d(self, "learning_rate", 0.01, "lambda"), "learning_rate"),
                reward_bound=common.as_float(d(self, "reward_bound", 20.0, "Rb"), "reward_bound"),
                convergence_threshold=common.as_float(
                    d(self, "convergence_threshold", 0.95, "probability"), "convergence_threshold"
                ),
                reinforcement=common.as_choice(
                    d(self, "reinforcement", "paper", "eq. 15 variant"), "reinforcement", ("paper", "spec")
                ),
            )
        except ValueError as exc:
            raise common.ConfigError(str(exc)) from None
        mpc_node = str(d(self, "mpc_node", "mpc_guidance", "name of the MPC node"))
        self.apply_weights = common.as_choice(
            d(self, "apply_weights", "best", "weights set on the MPC at the end"), "apply_weights",
            APPLY_CHOICES,
        )
        self.shutdown_on_finish = bool(d(self, "shutdown_on_finish", False, "exit when finished"))

        self.done: Future | None = Future() if self.shutdown_on_finish else None
        self.state = "idle"  # idle | running | stopping | finished | failed
        self.summary: dict[str, Any] | None = None
        self.episode_wall_times: list[float] = []
        self._acc = EpisodeAccumulator(self.episode_steps, self.target)
        self._stop_requested = threading.Event()
        self._closing = threading.Event()
        self._thread: threading.Thread | None = None
        self._runs = 0
        self._names = automaton_names(self.config)

        self.create_subscription(Odometry, "odom", self._acc.feed, DEEP_QOS)
        self._episode_pub = self.create_publisher(Float64MultiArray, "fala/episode", MONITOR_QOS)
        self._prob_pub = self.create_publisher(Float64MultiArray, "fala/probabilities", LATCHED_QOS)
        self._param_client = self.create_client(SetParameters, f"{mpc_node}/set_parameters")
        self._reset_client = self.create_client(Trigger, "reset")
        self.create_service(Trigger, "fala/start", self._on_start)
        self.create_service(Trigger, "fala/stop", self._on_stop)
        self.get_logger().info(
            f"FALA tuner: out_dir {self.out_dir}, seed {self.seed}, max {self.max_iterations} "
            f"iterations of {self.episode_steps} steps, MPC {self._name_of(self._param_client)}, plant "
            f"{self._name_of(self._reset_client)}" + ("" if self.autostart else "; waiting for fala/start")
        )
        if self.autostart:
            self._start()

    # -- services ---------------------------------------------------------------------------
    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._thread is not None and self._thread.is_alive():
            response.success, response.message = False, f"already {self.state}"
            return response
        self._start()
        response.success = True
        response.message = f"tuning started in {self.out_dir}" + (" (continuing)" if self._runs > 1 else "")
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
        resume = self.resume or self._runs > 1
        self.state = "running"
        self._thread = threading.Thread(target=self._worker, args=(resume,), name="fala", daemon=True)
        self._thread.start()

    # -- the tuning loop (worker thread) ---------------------------------------------------
    def _metadata(self) -> dict[str, Any]:
        return {"evaluator": "ros", "steps": self.episode_steps, "target": self.target.tolist()}

    def _run(self, resume: bool, max_iterations: int) -> dict[str, Any]:
        return run_tuning(
            self.out_dir, self._evaluate, seed=self.seed, max_iterations=max_iterations,
            config=self.config, resume=resume, overwrite=self.overwrite and not resume,
            metadata=self._metadata(), on_iteration=self._on_iteration,
        )

    def _worker(self, resume: bool) -> None:
        code = 0
        try:
            try:
                self.summary = self._run(resume, self.max_iterations)
            except TuningStopped:
                if self._closing.is_set():
                    raise
                from ..core.tuning import load_checkpoint

                done = int(load_checkpoint(self.out_dir)["iteration"])
                self.get_logger().info(f"stopped after {done} iterations; completing the files")
                self._stop_requested.clear()
                self.summary = self._run(True, done)
            self._log_summary()
            self._apply_final_weights()
            self.state = "finished"
        except TuningStopped:
            self.state = "stopped"
            code = 0
        except (EvaluationFailed, ValueError, OSError) as exc:
            self.state = "failed"
            code = 1
            common.exit_logger(self, NODE_NAME).error(f"tuning failed: {exc}")
        except Exception as exc:  # a bug, or rclpy failing at shutdown: never die silently
            self.state = "failed"
            code = 1
            common.exit_logger(self, NODE_NAME).error(f"tuning failed: {type(exc).__name__}: {exc}")
        if self.done is not None and not self._closing.is_set():
            self.done.set_result(code)

    def _stopping(self) -> bool:
        return self._stop_requested.is_set() or self._closing.is_set() or not self.context.ok()

    def _evaluate(self, q: np.ndarray, r: np.ndarray) -> float:
        """Episode cost of (q, r) flown through ROS (module docstring), with retries."""
        last: Exception | None = None
        for attempt in range(1, self.max_attempts + 1):
            if self._stopping():
                raise TuningStopped()
            try:
                t0 = time.perf_counter()
                self._set_mpc_parameters(q, r)
                cost = self._fly_episode()
                self.episode_wall_times.append(time.perf_counter() - t0)
                return cost
            except EvaluationFailed as exc:
                last = exc
                self.get_logger().warn(f"episode attempt {attempt}/{self.max_attempts} failed: {exc}")
        raise EvaluationFailed(f"no episode after {self.max_attempts} attempts (last: {last})")

    def _call(self, client, request, what: str):
        """Call a service and wait for the answer; EvaluationFailed on time-out."""
        deadline = time.monotonic() + self.service_timeout
        while not client.service_is_ready():
            if self._stopping():
                raise TuningStopped()
            if time.monotonic() > deadline:
                raise EvaluationFailed(f"{what} service {self._name_of(client)} not available")
            time.sleep(0.02)
        event = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: event.set())
        while not event.wait(0.05):
            if self._stopping():
                client.remove_pending_request(future)
                raise TuningStopped()
            if time.monotonic() > deadline:
                client.remove_pending_request(future)
                raise EvaluationFailed(
                    f"{what} service {self._name_of(client)} did not answer in {self.service_timeout} s"
                )
        if future.exception() is not None:
            raise EvaluationFailed(f"{what} service failed: {future.exception()}")
        return future.result()

    def _name_of(self, client) -> str:
        """Fully resolved name of a client's service (for log lines)."""
        return self.resolve_service_name(client.srv_name)

    def _set_mpc_parameters(self, q: np.ndarray, r: np.ndarray, target: bool = True) -> None:
        params = [
            Parameter("q_weights", Parameter.Type.DOUBLE_ARRAY, [float(v) for v in q]),
            Parameter("r_weights", Parameter.Type.DOUBLE_ARRAY, [float(v) for v in r]),
        ]
        if target:
            params.append(Parameter("target", Parameter.Type.DOUBLE_ARRAY, self.target.tolist() + [0.0]))
        req = SetParameters.Request(parameters=[p.to_parameter_msg() for p in params])
        res = self._call(self._param_client, req, "MPC set_parameters")
        bad = [f"{p.name}: {r_.reason}" for p, r_ in zip(params, res.results) if not r_.successful]
        if bad or len(res.results) != len(params):
            raise ValueError(f"the MPC rejected the weights q={list(q)}, r={list(r)}: {bad}")

    def _fly_episode(self) -> float:
        acc = self._acc
        with acc._cond:
            gen0 = acc.generation
        res = self._call(self._reset_client, Trigger.Request(), "plant reset")
        if not res.success:
            raise EvaluationFailed(f"plant reset refused: {res.message}")
        ok = acc.wait(lambda: acc.generation > gen0 and acc.done, self.episode_timeout, self._stopping)
        if not ok:
            with acc._cond:
                started = acc.generation > gen0
                count = acc.count
            raise EvaluationFailed(
                f"episode not complete within {self.episode_timeout} s ("
                + (f"{count}/{self.episode_steps} steps" if started else
                   "no odometry stamped 0 after the reset: is the plant in lockstep mode?")
                + ")"
            )
        with acc._cond:
            if acc.gap:
                raise EvaluationFailed("odometry of the episode incomplete (a step was missed)")
            return acc.cost()

    # -- publishing and the end --------------------------------------------------------------
    def _on_iteration(self, info: IterationInfo) -> None:
        step, fala = info.step, info.fala
        q, r = fala.weights_for(step.indices)
        best = fala.best
        values = [step.iteration, step.cost, step.rc, step.reward, fala.min_max_probability,
                  step.j_min, step.j_mean, best[2] if best is not None else math.nan]
        msg = Float64MultiArray()
        labels = ",".join(EPISODE_FIELDS + self._names)
        n = len(values) + len(q) + len(r)
        msg.layout.dim = [MultiArrayDimension(label=labels, size=n, stride=n)]
        msg.data = array.array("d", [float(v) for v in values] + q.tolist() + r.tolist())
        self._episode_pub.publish(msg)
        self._publish_probabilities(fala.probabilities)
        self.get_logger().info(
            f"iteration {step.iteration}: cost {step.cost:.6g}, best {values[7]:.6g}, "
            f"min max-p {fala.min_max_probability:.3f}", throttle_duration_sec=5.0,
        )

    def _publish_probabilities(self, p: np.ndarray) -> None:
        msg = Float64MultiArray()
        na, nb = p.shape
        msg.layout.dim = [
            MultiArrayDimension(label="automaton", size=na, stride=na * nb),
            MultiArrayDimension(label="action", size=nb, stride=nb),
        ]
        data = array.array("d")
        data.frombytes(np.ascontiguousarray(p, dtype=float).tobytes())
        msg.data = data
        self._prob_pub.publish(msg)

    def _log_summary(self) -> None:
        s = self.summary or {}
        times = self.episode_wall_times
        per = sum(times) / len(times) if times else math.nan
        self.get_logger().info(
            f"tuning finished: {s.get('iterations')} iterations, converged {s.get('converged')}, "
            f"best cost {s.get('best_cost')}, learned cost {s.get('learned_cost')}, "
            f"{per:.3f} s per episode through ROS; files in {self.out_dir}"
        )

    def final_weights(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The weights ``apply_weights`` selects from the summary (None for ``none``)."""
        s = self.summary
        if s is None or self.apply_weights == "none":
            return None
        learned = (np.array(s["learned_q"]), np.array(s["learned_r"]))
        if self.apply_weights == "learned" or s.get("best_q") is None:
            return learned
        if s["best_cost"] is not None and s["best_cost"] < s["learned_cost"]:
            return np.array(s["best_q"]), np.array(s["best_r"])
        return learned

    def _apply_final_weights(self) -> None:
        w = self.final_weights()
        if w is None:
            return
        try:
            self._set_mpc_parameters(*w, target=False)
        except EvaluationFailed as exc:
            self.get_logger().error(f"could not apply the final weights to the MPC: {exc}")
            return
        self.get_logger().info(f"applied {self.apply_weights} weights q={w[0].tolist()}, r={w[1].tolist()}")

    def close(self) -> None:
        """Abandon the current episode and wait for the worker (the checkpoint stays valid)."""
        self._closing.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)


def main(args: list[str] | None = None) -> int:
    """Run the tuner until finished (``shutdown_on_finish``) or SIGINT / SIGTERM."""
    return common.run_node(TunerNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
