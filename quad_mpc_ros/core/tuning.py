"""The FALA weight-tuning loop (SPEC 8), ROS-free, checkpointed and exactly resumable.

One iteration: the automata sample weights (q, r), ``evaluate(q, r) -> float`` returns the episode
cost J_LA (eq. 14), the automata are updated (eqs. 15-17). The offline command ``quad-mpc tune``
evaluates with :class:`EpisodeEvaluator` (:func:`~quad_mpc_ros.core.episode.run_episode`); a ROS
tuner node can pass its own evaluator. Files written in the output directory:

- ``history.csv``: one row per iteration (:data:`HISTORY_COLUMNS`): iteration, cost, rc, reward,
  the 16 sampled weights, min_max_prob (smallest of the automata's largest probabilities), then
  j_min, j_mean, best_cost. Appended, flushed and fsynced row by row.
- ``probabilities.csv``: iteration and every automaton's action probabilities *after* the
  iteration's update (columns ``p_<automaton>_<action index>``), for Fig. 2. Same policy.
- ``checkpoint.json``: the complete loop state (FALA state with its random generator, settings,
  accumulated wall time), replaced atomically (temp file, fsync, ``os.replace``) after every
  iteration, or after every batch with ``workers > 1``.
- ``learned_weights.yaml``: the learned weights, each automaton's most probable action, as a ROS
  parameter file for ``mpc_guidance`` (:func:`~quad_mpc_ros.core.weights.save_weights`).
- ``summary.json``: ``iterations``, ``converged``, ``best_cost``, ``learned_cost`` (cost of the
  learned weights, evaluated once at the end), ``learned_q``, ``learned_r``, ``wall_time_s``,
  ``seed`` and a few more settings.

Order inside an iteration: CSV rows first, then the checkpoint. A kill (SIGKILL included) at any
moment therefore leaves a checkpoint of iteration n and CSV files with n or n + 1 (possibly
partial) rows; ``resume=True`` truncates the CSVs to the checkpoint's n rows and continues from
the checkpointed state, so the files and the result equal those of an uninterrupted run with the
same seed (wall time aside), provided the evaluator is deterministic.

Parallel evaluation (``workers = K > 1``) changes the algorithm: K weight sets are drawn from the
*same* distribution, evaluated in K processes, then the K updates are applied one after another
in draw order (stopping at convergence). The sampling distribution thus lags up to K - 1 updates
behind the paper's sequential algorithm. ``workers = 1`` (default) is the paper's algorithm.

Cost cache (default on): the evaluator is assumed deterministic, so a weight set sampled again is
not re-flown; its cost is taken from an in-memory cache. Results are identical either way.
"""
from __future__ import annotations

import csv
import json
import math
import os
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .fala import AUTOMATON_NAMES, FALA, FalaConfig, FalaStep
from .params import QuadParams
from .weights import PAPER_LEARNED, WeightSet, save_weights
from .atomic import atomic_write_text  # noqa: F401  (also used by the commands)

HISTORY_FILE = "history.csv"
PROBABILITIES_FILE = "probabilities.csv"
CHECKPOINT_FILE = "checkpoint.json"
LEARNED_FILE = "learned_weights.yaml"
SUMMARY_FILE = "summary.json"
CHECKPOINT_VERSION = 1
DEFAULT_MAX_ITERATIONS = 20000

Evaluator = Callable[[np.ndarray, np.ndarray], float]


def history_columns(config: FalaConfig = FalaConfig()) -> list[str]:
    """Header of ``history.csv`` for ``config`` (weights named after :data:`AUTOMATON_NAMES`)."""
    return (
        ["iteration", "cost", "rc", "reward"]
        + automaton_names(config)
        + ["min_max_prob", "j_min", "j_mean", "best_cost"]
    )


def automaton_names(config: FalaConfig = FalaConfig()) -> list[str]:
    """Names of the automata: ``q_x`` ... for the 12 + 4 default layout, else ``q_i`` / ``r_i``."""
    if (config.n_q, config.n_r) == (12, 4):
        return list(AUTOMATON_NAMES)
    return [f"q_{i}" for i in range(config.n_q)] + [f"r_{i}" for i in range(config.n_r)]


def probability_columns(config: FalaConfig = FalaConfig()) -> list[str]:
    """Header of ``probabilities.csv``: iteration, then ``p_<automaton>_<action index>``."""
    return ["iteration"] + [
        f"p_{name}_{i}" for name in automaton_names(config) for i in range(config.n_actions)
    ]


HISTORY_COLUMNS = history_columns()


# ---- evaluators --------------------------------------------------------------------------
@dataclass(frozen=True)
class EpisodeEvaluator:
    """Episode cost of (q, r) on the paper scenario: ``run_episode(q, r, steps=..., ...).cost``.

    steps: Nt; params: vehicle/controller parameters; options: extra ``run_episode`` keyword
    arguments. Picklable, so it can run in worker processes.
    """

    steps: int = 150
    params: QuadParams = field(default_factory=QuadParams)
    options: Mapping[str, Any] = field(default_factory=dict)

    def __call__(self, q: np.ndarray, r: np.ndarray) -> float:
        from .episode import run_episode

        return float(run_episode(q, r, steps=self.steps, params=self.params, **self.options).cost)


@dataclass(frozen=True)
class SyntheticEvaluator:
    """Cheap deterministic stand-in for an episode (tests, measurements of the loop itself).

    cost = sum_j (log2(1 + w_j) - log2(1 + t_j))^2 over the 16 weights w = [q, r] and the target
    weights t (default: the paper's eq. 20 values), so each automaton has one known best action.
    delay: seconds slept per evaluation (to emulate a slow episode).
    """

    target_q: tuple[float, ...] = tuple(PAPER_LEARNED.q.tolist())
    target_r: tuple[float, ...] = tuple(PAPER_LEARNED.r.tolist())
    delay: float = 0.0

    def __call__(self, q: np.ndarray, r: np.ndarray) -> float:
        if self.delay > 0:
            time.sleep(self.delay)
        w = np.concatenate([np.asarray(q, float), np.asarray(r, float)])
        t = np.concatenate([self.target_q, self.target_r])
        if w.shape != t.shape:
            raise ValueError(f"weights must have {t.size} entries, got {w.size}")
        return float(np.sum((np.log2(1.0 + w) - np.log2(1.0 + t)) ** 2))


# ---- files ---------------------------------------------------------------------------------
def load_checkpoint(out_dir: str | os.PathLike) -> dict[str, Any] | None:
    """The checkpoint in ``out_dir`` as a dict, or None if there is none."""
    path = Path(out_dir) / CHECKPOINT_FILE
    if not path.is_file():
        return None
    with open(path) as fh:
        try:
            ckpt = json.load(fh)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(ckpt, dict) or ckpt.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{path}: not a version-{CHECKPOINT_VERSION} tuning checkpoint")
    return ckpt


def _truncate_rows(path: Path, n_rows: int) -> None:
    """Keep the header and the first ``n_rows`` complete rows of a CSV file, drop the rest."""
    with open(path, "rb") as fh:
        data = fh.read()
    pos, lines = 0, 0
    while lines < n_rows + 1:
        nl = data.find(b"\n", pos)
        if nl < 0:
            raise ValueError(
                f"{path}: has {max(lines - 1, 0)} complete rows, the checkpoint needs {n_rows}"
            )
        pos, lines = nl + 1, lines + 1
    if pos < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(pos)
            fh.flush()
            os.fsync(fh.fileno())


class _RowWriter:
    """Append CSV rows to a file; every row is flushed and fsynced."""

    def __init__(self, path: Path, header: list[str], fresh: bool) -> None:
        if fresh:
            with open(path, "w", newline="") as fh:
                csv.writer(fh, lineterminator="\n").writerow(header)
                fh.flush()
                os.fsync(fh.fileno())
        else:
            with open(path, newline="") as fh:
                found = next(csv.reader(fh), None)
            if found != header:
                raise ValueError(f"{path}: header does not match this run's columns")
        self._fh = open(path, "a", newline="")
        self._writer = csv.writer(self._fh, lineterminator="\n")

    def write(self, row: list[Any]) -> None:
        self._writer.writerow(row)
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


def _fmt(v: float) -> str:
    """Exact, locale-free float text (repr round-trips)."""
    return repr(float(v))


# ---- loop ----------------------------------------------------------------------------------
@dataclass
class IterationInfo:
    """Passed to ``on_iteration`` after each iteration: the update, the automata, wall time (s)."""

    step: FalaStep
    fala: FALA
    max_iterations: int
    wall_time_s: float


def _settings(seed: int, workers: int, config: FalaConfig, metadata: Mapping[str, Any]) -> dict:
    return {
        "seed": int(seed),
        "workers": int(workers),
        "fala": config.to_dict(),
        "metadata": json.loads(json.dumps(dict(metadata))),
    }


def run_tuning(
    out_dir: str | os.PathLike,
    evaluate: Evaluator | None = None,
    *,
    seed: int = 0,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    config: FalaConfig = FalaConfig(),
    resume: bool = False,
    overwrite: bool = False,
    workers: int = 1,
    cache: bool = True,
    metadata: Mapping[str, Any] | None = None,
    on_iteration: Callable[[IterationInfo], None] | None = None,
    executor: Executor | None = None,
) -> dict[str, Any]:
    """Learn the MPC weights with FALA until converged or ``max_iterations``; returns the summary.

    evaluate: ``(q (n_q,), r (n_r,)) -> cost`` (default :class:`EpisodeEvaluator()`), must be
    deterministic for exact resumption, and picklable when ``workers > 1``.
    seed: seeds the automata's generator. resume: continue from ``out_dir/checkpoint.json``
    (a fresh start when there is none); the seed, workers, FALA config and ``metadata`` (e.g.
    the evaluator's settings) must match the checkpoint's, else ValueError.
    overwrite: allow a fresh start in a directory that already holds a checkpoint.
    executor: where a batch (``workers > 1``) is evaluated instead of a process pool of
    ``workers`` (e.g. a thread pool flying one episode per simulated ROS vehicle); not shut down
    here. Where episodes run never changes a result.
    See the module docstring for the files written.
    """
    if (
        isinstance(max_iterations, bool)
        or int(max_iterations) != max_iterations
        or max_iterations < 0
    ):
        raise ValueError(f"max_iterations must be a non-negative integer, got {max_iterations!r}")
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    max_iterations, workers = int(max_iterations), int(workers)
    evaluate = EpisodeEvaluator() if evaluate is None else evaluate
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    settings = _settings(seed, workers, config, metadata or {})
    for stale in out.glob(f".{CHECKPOINT_FILE}.*.tmp"):
        stale.unlink(missing_ok=True)

    ckpt = load_checkpoint(out) if resume or not overwrite else None
    if ckpt is not None and not resume:
        raise ValueError(
            f"out {out} already holds a tuning run; pass resume to continue it or overwrite"
        )
    if ckpt is not None:
        for key in ("seed", "workers", "fala", "metadata"):
            if ckpt["settings"].get(key) != settings[key]:
                raise ValueError(
                    f"{key} {settings[key]!r} differs from the checkpoint's "
                    f"{ckpt['settings'].get(key)!r} (resume with the same settings)"
                )
        fala = FALA.from_state_dict(ckpt["fala"])
        wall_before = float(ckpt["wall_time_s"])
        _truncate_rows(out / HISTORY_FILE, fala.iteration)
        _truncate_rows(out / PROBABILITIES_FILE, fala.iteration)
    else:
        fala = FALA(config, seed=seed)
        wall_before = 0.0
    fresh = ckpt is None
    names = automaton_names(config)
    history = _RowWriter(out / HISTORY_FILE, history_columns(config), fresh)
    probs = _RowWriter(out / PROBABILITIES_FILE, probability_columns(config), fresh)
    t_start = time.perf_counter()
    costs: dict[bytes, float] | None = {} if cache else None
    own_executor = executor is None and workers > 1
    if own_executor:
        executor = ProcessPoolExecutor(workers)
    elif workers == 1:
        executor = None

    def wall() -> float:
        return wall_before + (time.perf_counter() - t_start)

    def cost_of(q: np.ndarray, r: np.ndarray) -> float:
        key = np.concatenate([q, r]).tobytes()
        if costs is not None and key in costs:
            return costs[key]
        c = float(evaluate(q, r))
        if costs is not None:
            costs[key] = c
        return c

    def evaluate_batch(batch: list[np.ndarray]) -> list[float]:
        weights = [fala.weights_for(idx) for idx in batch]
        if executor is None:
            return [cost_of(q, r) for q, r in weights]
        keys = [np.concatenate(w).tobytes() for w in weights]
        todo = {k: w for k, w in zip(keys, weights) if costs is None or k not in costs}
        futures = {k: executor.submit(evaluate, *w) for k, w in todo.items()}
        done = {k: float(f.result()) for k, f in futures.items()}
        if costs is not None:
            costs.update(done)
        return [done[k] if k in done else costs[k] for k in keys]

    def record(step: FalaStep) -> None:
        q, r = fala.weights_for(step.indices)
        best = fala.best
        history.write(
            [step.iteration, _fmt(step.cost), _fmt(step.rc), _fmt(step.reward)]
            + [f"{w:g}" for w in np.concatenate([q, r])]
            + [_fmt(fala.min_max_probability), _fmt(step.j_min), _fmt(step.j_mean)]
            + [_fmt(best[2])]
        )
        probs.write([step.iteration] + [f"{p:.6g}" for p in fala.probabilities.ravel()])

    def checkpoint() -> None:
        state = {
            "version": CHECKPOINT_VERSION,
            "settings": settings,
            "iteration": fala.iteration,
            "converged": fala.converged,
            "max_iterations": max_iterations,
            "wall_time_s": wall(),
            "fala": fala.state_dict(),
        }
        atomic_write_text(out / CHECKPOINT_FILE, json.dumps(state, indent=1) + "\n")

    try:
        if fresh:
            checkpoint()  # iteration 0: a resume right after start-up finds consistent files
        while not fala.converged and fala.iteration < max_iterations:
            k = min(workers, max_iterations - fala.iteration)
            batch = [fala.draw_indices() for _ in range(k)]
            batch_costs = evaluate_batch(batch)
            for idx, c in zip(batch, batch_costs):
                if not math.isfinite(c):
                    q, r = fala.weights_for(idx)
                    raise ValueError(
                        f"evaluator returned a non-finite cost {c!r} for q={q.tolist()}, "
                        f"r={r.tolist()}"
                    )
                step = fala.update(c, idx)
                record(step)
                if on_iteration is not None:
                    on_iteration(IterationInfo(step, fala, max_iterations, wall()))
                if fala.converged:
                    break
            checkpoint()
        q, r = fala.most_probable()
        learned_cost = cost_of(q, r)
        save_weights(WeightSet("learned", q, r), out / LEARNED_FILE)
        best = fala.best
        summary = {
            "iterations": fala.iteration,
            "converged": fala.converged,
            "best_cost": None if best is None else best[2],
            "learned_cost": learned_cost,
            "learned_q": q.tolist(),
            "learned_r": r.tolist(),
            "wall_time_s": wall(),
            "seed": int(seed),
            "best_q": None if best is None else best[0].tolist(),
            "best_r": None if best is None else best[1].tolist(),
            "best_iteration": fala.best_iteration,
            "min_max_probability": fala.min_max_probability,
            "max_iterations": max_iterations,
            "workers": workers,
            "reinforcement": config.reinforcement,
            "fala": config.to_dict(),
            "metadata": settings["metadata"],
            "automata": names,
        }
        atomic_write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
        checkpoint()
        return summary
    finally:
        history.close()
        probs.close()
        if own_executor and executor is not None:
            executor.shutdown(cancel_futures=True)
