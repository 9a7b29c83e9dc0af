# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The paper's figures (Figs. 2-6) as PNG files, from plain arrays (no ROS, no episode objects).

The same functions serve ``quad-mpc simulate`` (arrays from an EpisodeResult) and
``quad-mpc report`` (arrays read back from an MCAP log). matplotlib runs on the Agg backend.
"""
from __future__ import annotations

from pathlib import Path
from collections.abc import Mapping

import numpy as np

from .backend import pyplot, save


def plot_positions(
    time: np.ndarray, positions: np.ndarray, targets: np.ndarray | None, path: str | Path
) -> Path:
    """Fig. 3: x, y, z (m) vs time (s). positions, targets: (T, 3)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, name in enumerate("xyz"):
        (line,) = ax.plot(time, positions[:, i], label=name)
        if targets is not None:
            ax.plot(time, targets[:, i], "--", color=line.get_color(), lw=0.8,
                    label=f"{name} target")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position (m)")
    ax.set_title("Position vs time (Fig. 3)")
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=2, fontsize=8)
    return save(fig, path)


def plot_stage_cost(time: np.ndarray, stage_cost: np.ndarray, path: str | Path) -> Path:
    """Fig. 4: MPC stage cost dX'QdX + dU'RdU (dimensionless) vs time (s)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(time, stage_cost)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("stage cost (-)")
    ax.set_yscale("log" if np.all(np.asarray(stage_cost) > 0) else "linear")
    ax.set_title("MPC stage cost vs time (Fig. 4)")
    ax.grid(True, alpha=0.3)
    return save(fig, path)


def plot_perturbations(time: np.ndarray, g0: np.ndarray, path: str | Path) -> Path:
    """Fig. 6: applied perturbations g_0 (T, 4) vs time (s); g1 in N, g2, g3 in N, g4 in N m."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    units = ["N", "N", "N", "N m"]
    for i in range(4):
        ax.plot(time, g0[:, i], label=f"g{i + 1} ({units[i]})")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("perturbation g_0")
    ax.set_title("Perturbations on the stabilising law (Fig. 6)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)


def plot_accumulated_error(
    series: Mapping[str, tuple[np.ndarray, np.ndarray]], path: str | Path
) -> Path:
    """Fig. 5: accumulated squared tracking error sum e^2 (m^2) vs time (s), one line per set.

    series: name -> (time (T,), tracking error e (T,) in m).
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, (t, e) in series.items():
        ax.plot(t, np.cumsum(np.asarray(e) ** 2), label=name)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("accumulated error sum e^2 (m^2)")
    ax.set_title("Accumulated tracking error (Fig. 5)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path)


def plot_probabilities(
    probabilities: np.ndarray,
    path: str | Path,
    iterations: np.ndarray | None = None,
    actions: tuple[float, ...] | None = None,
    automata: Mapping[str, int] | None = None,
) -> Path:
    """Fig. 2: probability of the chosen action of the x, y, z automata vs iteration.

    probabilities: (K, Nr, Na) distributions after each of K updates; the chosen action of an
    automaton is its most probable one after the last update. iterations: (K,) (default 1..K);
    actions: the Na weight values, for the legend; automata: label -> automaton index
    (default q_x, q_y, q_z = 0, 1, 2).
    """
    probabilities = np.asarray(probabilities, dtype=float)
    automata = automata or {"q_x": 0, "q_y": 1, "q_z": 2}
    it = np.arange(1, len(probabilities) + 1) if iterations is None else iterations
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, j in automata.items():
        p = probabilities[:, j, :]
        chosen = int(np.argmax(p[-1])) if len(p) else 0
        label = f"{name} (weight {actions[chosen]:g})" if actions is not None else name
        ax.plot(it, p[:, chosen] if len(p) else [], label=label)
    ax.set_xlabel("iteration n")
    ax.set_ylabel("probability of chosen action (-)")
    ax.set_ylim(0, 1.02)
    ax.set_title("FALA convergence of the translational-position weights (Fig. 2)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return save(fig, path)
