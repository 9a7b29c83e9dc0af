# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``quad-mpc report LOG.mcap --out DIR``: the paper's figures and a summary from a log, no ROS.

Reads (by topic-name suffix, so a namespaced vehicle works; ``--namespace`` picks one):
``odom`` (nav_msgs/Odometry) -> Fig. 3 positions and Figs. 5 tracking error; ``mpc/status``
(DiagnosticArray, keys ``stage_cost`` and ``target``) -> Fig. 4 and the target;
``mpc/perturbation`` (Float64MultiArray (N, 4)) -> Fig. 6 (g_0); ``fala/probabilities``
(Float64MultiArray (16, 10)) -> Fig. 2 for a tuning log. Times are the message header stamps
(simulated time in lockstep) relative to the first odometry message.

A log may hold several episodes (a tuning run resets the plant, restarting sim time at 0): the
figures and summary are of one (``--episode``, default the last); Fig. 2 uses the whole log.
Tracking error e(t) = ||xi(t) - xi_target(t)||, cost = sum of e^2 over the episode's odometry
messages after the first (eq. 14: t = 1..Nt, the first message is the initial state).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="make the paper's plots and a summary from an MCAP log")
    p.add_argument("log", help="MCAP log (from recorder_node / quad-mpc bringup --record)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--namespace", default="", help="vehicle namespace to report (default: any)")
    p.add_argument("--episode", type=int, default=-1,
                   help="which episode of a multi-episode (tuning) log: 0, 1, ... or -1 = last")
    p.add_argument("--allow-truncated", action="store_true",
                   help="read the complete chunks of a log cut short by a crash")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..plotting import paper
    from ..mcap_io.flight import flight_cost, read_flight, tracking_errors
    from ..mcap_io.reader import open_log

    reader = open_log(args.log, allow_truncated=args.allow_truncated)
    flight = read_flight(reader, args.namespace, args.episode)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t, pos, tgt = flight["time"], flight["positions"], flight["targets"]
    err = tracking_errors(flight)
    figures = [paper.plot_positions(t, pos, tgt, out / "fig3_position.png")]
    if len(err) > 1:
        figures.append(paper.plot_accumulated_error(
            {Path(args.log).stem: (t[1:], err[1:])}, out / "fig5_accumulated_error.png"))
    if len(flight["stage_cost"]):
        figures.append(paper.plot_stage_cost(flight["stage_time"], flight["stage_cost"],
                                             out / "fig4_stage_cost.png"))
    if len(flight["g0"]):
        figures.append(paper.plot_perturbations(flight["g0_time"], flight["g0"],
                                                out / "fig6_perturbations.png"))
    probs = flight["probabilities"]
    if len(probs):
        figures.append(paper.plot_probabilities(probs, out / "fig2_probabilities.png"))
    summary = {
        "log": str(args.log),
        "complete_log": bool(reader.complete),
        "topics": flight["topics"],
        "odom_topic": flight["odom_topic"],
        "episodes": flight["episodes"],
        "episode": args.episode if args.episode >= 0 else flight["episodes"] + args.episode,
        "odom_messages": int(len(t)),
        "duration_s": float(t[-1]) if len(t) else 0.0,
        "cost": flight_cost(flight),
        "final_position_error_m": float(err[-1]),
        "max_stage_cost": float(np.max(flight["stage_cost"])) if len(flight["stage_cost"]) else None,
        "final_g0_norm": float(np.linalg.norm(flight["g0"][-1])) if len(flight["g0"]) else None,
        "tuning_updates": int(len(probs)),
        "figures": [p.name for p in figures],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"{args.log}: {summary['odom_messages']} odometry messages over "
          f"{summary['duration_s']:.1f} s, cost {summary['cost']:.1f}, final error "
          f"{summary['final_position_error_m']:.3f} m; {len(figures)} figures -> {out}")
    return 0
