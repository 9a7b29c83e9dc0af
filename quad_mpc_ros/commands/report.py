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
import ast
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


def _topic(topics: dict, suffix: str, type_name: str, namespace: str) -> str | None:
    """The recorded topic ending in ``suffix`` with type ``type_name`` (under ``namespace``)."""
    want = "/" + "/".join(s for s in (namespace.strip("/"), suffix) if s)
    candidates = sorted(
        t for t, info in topics.items()
        if info.type_name == type_name and (t == want or (not namespace and t.endswith("/" + suffix)))
    )
    return candidates[0] if candidates else None


def _stamp(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def _kv(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _episode_starts(stamps: list[float]) -> list[int]:
    """Indices where an episode starts: the first message and every stamp that goes back in
    time (the plant's ``reset`` restarts sim time, e.g. once per tuning iteration)."""
    return [0] + [i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1]]


def read_flight(reader, namespace: str = "", episode: int = -1) -> dict:
    """Arrays of one flight (episode) from an open LogReader.

    Returns time (s, from the episode's first odometry), positions (T, 3), targets (T, 3),
    stage cost and g_0 with their times, probabilities (K, 16, 10) over the whole log, and
    ``episodes`` (how many the log holds). ``episode`` selects one (Python index; default
    the last). Status and perturbation messages belong to the episode whose odometry they
    follow in log time; ``mpc/perturbation`` has no header, so each gets the stamp of the
    latest odometry received before it, the state it was planned from.
    """
    topics = reader.topics
    odom = _topic(topics, "odom", "nav_msgs/msg/Odometry", namespace)
    if odom is None:
        raise ValueError(f"{reader.path}: no nav_msgs/Odometry 'odom' topic in the log "
                         f"(topics: {sorted(topics)})")
    status = _topic(topics, "mpc/status", "diagnostic_msgs/msg/DiagnosticArray", namespace)
    pert = _topic(topics, "mpc/perturbation", "std_msgs/msg/Float64MultiArray", namespace)
    probs = _topic(topics, "fala/probabilities", "std_msgs/msg/Float64MultiArray", namespace)
    odom_log, t_odom, pos = [], [], []
    stat, tgt, perts, prob_rows = [], [], [], []  # (log time, stamp, value)
    wanted = [t for t in (odom, status, pert, probs) if t]
    for msg in reader.messages(wanted):
        m = reader.decode(msg)
        if msg.topic == odom:
            stamp = _stamp(m.header)
            if t_odom and stamp == t_odom[-1]:
                continue  # the same step offered again (lockstep retry): counted once
            p = m.pose.pose.position
            odom_log.append(msg.log_time)
            t_odom.append(stamp)
            pos.append((p.x, p.y, p.z))
        elif msg.topic == status and m.status:
            kv = _kv(m.status[0])
            try:
                sc = float(kv.get("stage_cost", "nan"))
            except ValueError:
                sc = float("nan")
            if np.isfinite(sc):
                stat.append((msg.log_time, _stamp(m.header), sc))
            if "target" in kv:
                try:
                    tgt.append((msg.log_time, _stamp(m.header), list(ast.literal_eval(kv["target"]))[:3]))
                except (ValueError, SyntaxError):
                    pass
        elif msg.topic == pert:
            data = np.asarray(m.data, dtype=float)
            if data.size >= 4 and t_odom:
                perts.append((msg.log_time, t_odom[-1], data.reshape(-1, 4)[0]))
        elif msg.topic == probs:
            data = np.asarray(m.data, dtype=float)
            if data.size == 160:
                prob_rows.append(data.reshape(16, 10))
    if not t_odom:
        raise ValueError(f"{reader.path}: the odometry topic {odom} has no messages")
    starts = _episode_starts(t_odom)
    try:
        first = starts[episode]
    except IndexError:
        raise ValueError(f"{reader.path}: episode {episode} not in the log "
                         f"({len(starts)} episodes)") from None
    nxt = starts[starts.index(first) + 1] if first != starts[-1] else len(t_odom)
    lo = odom_log[first]
    hi = odom_log[nxt] if nxt < len(t_odom) else float("inf")

    def within(rows):
        return [r for r in rows if lo <= r[0] < hi]

    t0 = t_odom[first]
    time = np.asarray(t_odom[first:nxt]) - t0
    positions = np.asarray(pos[first:nxt])
    # target at each odometry time: the latest reported before it (origin before any report)
    targets = np.zeros_like(positions)
    tg = within(tgt)
    if tg:
        tt = np.asarray([r[1] for r in tg]) - t0
        tv = np.asarray([r[2] for r in tg], dtype=float)
        idx = np.searchsorted(tt, time, side="right") - 1
        targets[idx >= 0] = tv[idx[idx >= 0]]
    st, pe = within(stat), within(perts)
    return {
        "topics": {t: i.message_count for t, i in topics.items()},
        "odom_topic": odom,
        "episodes": len(starts),
        "time": time, "positions": positions, "targets": targets,
        "stage_time": np.asarray([r[1] for r in st]) - t0,
        "stage_cost": np.asarray([r[2] for r in st]),
        "g0_time": np.asarray([r[1] for r in pe]) - t0,
        "g0": np.asarray([r[2] for r in pe]).reshape(-1, 4),
        "probabilities": np.asarray(prob_rows).reshape(-1, 16, 10),
    }


def run(args: argparse.Namespace) -> int:
    from .. import plots
    from ..mcap_io.reader import open_log

    reader = open_log(args.log, allow_truncated=args.allow_truncated)
    flight = read_flight(reader, args.namespace, args.episode)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t, pos, tgt = flight["time"], flight["positions"], flight["targets"]
    err = np.linalg.norm(pos - tgt, axis=1)
    figures = [plots.plot_positions(t, pos, tgt, out / "fig3_position.png")]
    if len(err) > 1:
        figures.append(plots.plot_accumulated_error(
            {Path(args.log).stem: (t[1:], err[1:])}, out / "fig5_accumulated_error.png"))
    if len(flight["stage_cost"]):
        figures.append(plots.plot_stage_cost(flight["stage_time"], flight["stage_cost"],
                                             out / "fig4_stage_cost.png"))
    if len(flight["g0"]):
        figures.append(plots.plot_perturbations(flight["g0_time"], flight["g0"],
                                                out / "fig6_perturbations.png"))
    probs = flight["probabilities"]
    if len(probs):
        figures.append(plots.plot_probabilities(probs, out / "fig2_probabilities.png"))
    summary = {
        "log": str(args.log),
        "complete_log": bool(reader.complete),
        "topics": flight["topics"],
        "odom_topic": flight["odom_topic"],
        "episodes": flight["episodes"],
        "episode": args.episode if args.episode >= 0 else flight["episodes"] + args.episode,
        "odom_messages": int(len(t)),
        "duration_s": float(t[-1]) if len(t) else 0.0,
        "cost": float(np.sum(err[1:] ** 2)),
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
