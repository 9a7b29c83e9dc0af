"""One flight (episode) of a recorded MCAP log as arrays: positions, targets, stage cost, g_0,
FALA probabilities (no ROS; the library behind ``quad-mpc report``).

Topics are found by name suffix, so a namespaced vehicle works (``namespace`` picks one):
``odom`` (nav_msgs/Odometry), ``mpc/status`` (DiagnosticArray, keys ``stage_cost`` and
``target``), ``mpc/perturbation`` (Float64MultiArray (N, 4)), ``fala/probabilities``
(Float64MultiArray (16, 10)). Times are header stamps (sim time in lockstep) relative to the
episode's first odometry. A stamp going back starts a new episode
(:func:`quad_mpc_ros.core.tracking.is_new_episode`: a plant ``reset``).
"""
from __future__ import annotations

import ast

import numpy as np

from ..core.tracking import episode_cost, is_new_episode, position_error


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
    return [0] + [i for i in range(1, len(stamps)) if is_new_episode(stamps[i - 1], stamps[i])]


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
                    target = list(ast.literal_eval(kv["target"]))[:3]
                except (ValueError, SyntaxError):
                    target = []
                if len(target) == 3:  # a status without a target (stale, before odometry): []
                    tgt.append((msg.log_time, _stamp(m.header), target))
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


def tracking_errors(flight: dict) -> np.ndarray:
    """e(t) = ||xi(t) - xi_target(t)|| (m), (T,), of a :func:`read_flight` result."""
    return np.array([position_error(p, t) for p, t in zip(flight["positions"], flight["targets"])])


def flight_cost(flight: dict) -> float:
    """Eq. 14 over the flight's odometry after the first (the initial state): e(1..Nt)."""
    return episode_cost(tracking_errors(flight)[1:])
