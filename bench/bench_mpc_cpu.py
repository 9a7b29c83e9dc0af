# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""CPU use of ``mpc_node`` answering odometry at a high rate (wall time, offset-free).

``mpc_node`` runs as its own process on a private ROS graph (own ``ROS_DOMAIN_ID``, localhost
discovery) in the environment bring-up gives a node (``suite.child_env``: single-threaded BLAS
unless ``OPENBLAS_NUM_THREADS`` is set, as the node's entry point), offset-free, holding its
start pose; this process publishes best-effort odometry of a hovering vehicle at ``--rate`` Hz
(stamped with the wall clock) for ``--seconds`` and counts the commands that come back. The
figure: the node's user + system CPU time over the measured window (``/proc``) divided by its
wall length, in % of one core; and that CPU time per answered message (ms), the figure that
depends least on how many messages a loaded machine let the node take (a best-effort reader of
depth 5 drops what it cannot take in time). ``threads_cpu_percent`` splits the figure by thread
name: ``main`` runs the executor and the Python callbacks, the others are the middleware's
(Fast DDS's receive, event and transport threads).

``--noise SIGMA``: Gaussian noise of SIGMA (m on the position, m/s on the velocity, seeded)
on each message. The default noiseless hover leaves d̂ at exactly 0, so every step is the
paper's closed-form step; with noise d̂ moves and every step is the offset-free tracking step
(docs/maths.md §11), the dearer one a real vehicle's odometry gets.

``--reference``: first the same stream against two bare rclpy echoes (``bench_ros.py``'s, on
the events executor, mpc_node's QoS), each answering every message with a constant-work
``WrenchStamped`` and nothing else: ``echo`` takes and publishes message objects (what a plain
rclpy node pays for these messages on this host), ``raw_echo`` serialised bytes, mpc_node's own
message path (it decodes the CDR itself). The result adds their figures (``reference_echo``,
``reference_raw_echo``), mpc_node's CPU per answer over each (``cpu_ratio_to_echo``,
``cpu_ratio_to_raw_echo``: figures that depend less on how busy the host is) and
``project_ms_per_answer``, mpc_node's CPU per answer less the raw echo's: what the node's own
Python (decoding, the guidance step, the command) costs in the running process.

``--param NAME:=VALUE`` (repeatable): an extra ``mpc_node`` parameter, e.g. ``command_rate:=10.0``
or ``latency_compensation:=true``, to price a setting on the same stream.

``--against DIR``: the same stream also against the ``mpc_node`` of another checkout (``DIR``, the
folder that holds its ``quad_mpc_ros`` package, e.g. a ``git worktree`` of an earlier commit;
put first on the node's ``PYTHONPATH``), in every run, before this one's (with ``--runs``, in
turn before and after it): the result adds its figures (``against``) and
``cpu_ratio_to_against``, this node's CPU per answer over the other's (a before/after ratio
measured side by side, minute by minute, so the host's load moves both).

``--runs K``: K measurements one after the other (the figure moves with the host's load from
minute to minute), printed as ``{"runs": [...], "summary": ...}``: min, median and max of the
main figures and how many runs stayed within the odometry-rate goal, 25 % of a core.

Run: ``python bench/bench_mpc_cpu.py [--rate 250] [--seconds 20] [--noise 0.002] [--param ...]
[--reference] [--against DIR] [--runs K]``; prints one JSON line.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_ros import _cpu_s, _domain, _stop, _thread_cpu_s  # noqa: E402  (the bench folder's shared helpers)


#: The bare rclpy echoes of ``--reference`` (``bench_ros.py --pp-echo events T node-qos ...``),
#: by their result key: message objects in and out (what a plain rclpy node pays), and the
#: serialised bytes in and out that mpc_node itself takes and publishes.
REFERENCES = {"echo": [], "raw_echo": ["raw"]}


def _drive(rate: float, seconds: float, pid: int, noise: float = 0.0) -> dict:
    """Publish odometry at ``rate`` Hz for ``seconds`` once the node answers; measure.
    ``noise``: standard deviation of the position (m) and velocity (m/s) noise, 0: none."""
    import numpy as np
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data

    rclpy.init()
    node = rclpy.create_node("cpu_probe")
    pub = node.create_publisher(Odometry, "odom", qos_profile_sensor_data)
    got, first_ns = [0], [0]  # answers to the odometry stamped first_ns (ns) or later

    def on_command(m: WrenchStamped) -> None:
        if m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec >= first_ns[0]:
            got[0] += 1

    node.create_subscription(WrenchStamped, "cmd/wrench", on_command, 10)
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "world", "base_link"
    msg.pose.pose.position.z, msg.pose.pose.orientation.w = 1.0, 1.0

    rng = np.random.default_rng(0)
    p, v = msg.pose.pose.position, msg.twist.twist.linear

    def send() -> None:
        msg.header.stamp = node.get_clock().now().to_msg()
        if noise > 0.0:
            e = rng.normal(0.0, noise, 6).tolist()
            p.x, p.y, p.z = e[0], e[1], 1.0 + e[2]
            v.x, v.y, v.z = e[3:]
        pub.publish(msg)

    deadline = time.monotonic() + 60.0
    while got[0] == 0 and time.monotonic() < deadline:  # discovery: until the first answer
        send()
        rclpy.spin_once(node, timeout_sec=0.05)
    if got[0] == 0:
        raise RuntimeError("mpc_node never answered")
    sent, got[0] = 0, 0
    first_ns[0] = node.get_clock().now().nanoseconds  # answers to discovery's messages not counted
    threads0, cpu0, t0 = _thread_cpu_s(pid), _cpu_s([pid])[0], time.monotonic()
    period, next_t = 1.0 / rate, t0
    while time.monotonic() - t0 < seconds:
        now = time.monotonic()
        if now >= next_t:
            send()
            sent += 1
            next_t += period
        rclpy.spin_once(node, timeout_sec=max(0.0, min(period, next_t - time.monotonic())))
    wall, cpu1, threads1 = time.monotonic() - t0, _cpu_s([pid])[0], _thread_cpu_s(pid)
    threads = {name: round(100.0 * (t - threads0.get(name, 0.0)) / wall, 2) for name, t in threads1.items()}
    busiest = sorted((kv for kv in threads.items() if kv[1] > 0.0), key=lambda kv: -kv[1])
    end = time.monotonic() + 2.0
    while time.monotonic() < end and got[0] < sent:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return {"rate_hz": rate, "noise": noise, "seconds": wall, "sent": sent, "answered": got[0],
            "achieved_rate_hz": sent / wall, "mpc_node_cpu_percent": 100.0 * (cpu1 - cpu0) / wall,
            "answered_fraction": got[0] / max(sent, 1),
            "cpu_ms_per_answer": 1e3 * (cpu1 - cpu0) / max(got[0], 1),
            "threads_cpu_percent": dict(busiest)}


def _measure(argv_node: list[str], env: dict, args: argparse.Namespace, name: str) -> dict:
    """Start the process ``argv_node``, drive it (``_drive``), stop it; its figures. Its output
    goes to ``$TMPDIR/bench_mpc_cpu_<pid>_<name>.log``."""
    log_path = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench_mpc_cpu_{os.getpid()}_{name}.log"
    log = open(log_path, "w")  # noqa: SIM115 (closed below)
    proc = subprocess.Popen(argv_node, stdout=log, stderr=subprocess.STDOUT, cwd="/", env=env)
    try:
        return _drive(args.rate, args.seconds, proc.pid, args.noise)
    finally:
        _stop(proc)
        log.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=250.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--noise", type=float, default=0.0, help="odometry noise, m and m/s (0: none)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                    help="an extra mpc_node parameter (repeatable), e.g. command_rate:=10.0")
    ap.add_argument("--reference", action="store_true",
                    help="first the same stream against bare rclpy echoes of objects and of bytes "
                         "(bench_ros.py's)")
    ap.add_argument("--against", type=Path, metavar="DIR",
                    help="also the mpc_node of another checkout (the folder holding its quad_mpc_ros), "
                         "in turn before and after this one's")
    ap.add_argument("--runs", type=int, default=1,
                    help="repeat the measurement (each with --reference's echoes first) and add a summary")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be >= 1")
    if args.against is not None and not (args.against / "quad_mpc_ros" / "nodes" / "mpc_node.py").is_file():
        ap.error(f"--against: no quad_mpc_ros/nodes/mpc_node.py under {args.against}")
    from quad_mpc_ros.ros_env import ensure_ament_prefix_path

    claim = _domain()
    os.environ["ROS_DOMAIN_ID"] = str(claim.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    ensure_ament_prefix_path(environ=os.environ)
    try:
        runs = []
        for k in range(args.runs):
            runs.append(_run(args, ours_first=bool(k % 2)))
            if args.runs > 1:
                print(f"run {k + 1}/{args.runs}: mpc_node {runs[-1]['mpc_node_cpu_percent']:.1f} % of a core",
                      file=sys.stderr, flush=True)
    finally:
        claim.release()
    print(json.dumps(runs[0] if args.runs == 1 else {"runs": runs, "summary": summary(runs)}))
    return 0


def _run(args: argparse.Namespace, ours_first: bool = False) -> dict:
    """One measurement: the reference echoes (``--reference``), then mpc_node and, with
    ``--against``, the other checkout's (before ours unless ``ours_first``: --runs alternates
    the order); its figures."""
    from quad_mpc_ros.suite import child_env

    argv_node = [sys.executable, "-m", "quad_mpc_ros.nodes.mpc_node", "--ros-args",
                 "-p", "offset_free:=true", "-p", "publish_path:=false", "-p", "publish_markers:=false"]
    for param in args.param:
        argv_node += ["-p", param]
    refs = {}
    if args.reference:  # the floor an rclpy node pays for these messages on this host
        for name, extra in REFERENCES.items():
            echo = [sys.executable, str(HERE / "bench_ros.py"), "--pp-echo", "events",
                    str(args.seconds + 120.0), "node-qos", *extra]
            refs[name] = _measure(echo, child_env(), args, name)
    other = None
    if args.against is not None and not ours_first:
        other = _measure_against(argv_node, args)
    # the node's environment as bring-up gives it (single-threaded BLAS, as its entry point)
    res = _measure(argv_node, child_env(), args, "mpc_node")
    if args.against is not None and ours_first:
        other = _measure_against(argv_node, args)
    if other is not None:
        res["against"] = other
        res["cpu_ratio_to_against"] = res["cpu_ms_per_answer"] / other["cpu_ms_per_answer"]
    for name, ref in refs.items():
        ref["echo_cpu_percent"] = ref.pop("mpc_node_cpu_percent")
        res[f"reference_{name}"] = ref
        res[f"cpu_ratio_to_{name}"] = res["cpu_ms_per_answer"] / ref["cpu_ms_per_answer"]
    if "raw_echo" in refs:  # what mpc_node's own Python adds per message to its message path
        res["project_ms_per_answer"] = res["cpu_ms_per_answer"] - refs["raw_echo"]["cpu_ms_per_answer"]
    return res


def _measure_against(argv_node: list[str], args: argparse.Namespace) -> dict:
    """``_measure`` of the node of the checkout ``args.against``: its folder first on the node's
    ``PYTHONPATH`` (the node runs in /, so that package, not this one, is imported)."""
    from quad_mpc_ros.suite import child_env

    env = child_env()
    first = [str(args.against.resolve()), env.get("PYTHONPATH", "")]
    env["PYTHONPATH"] = os.pathsep.join(p for p in first if p)
    return _measure(argv_node, env, args, "against")


#: The odometry-rate goal: mpc_node within a quarter of one core at 250 Hz (% of one core).
GOAL_PERCENT = 25.0
#: The figures :func:`summary` gives min, median and max of (the ones a run has).
SUMMARY_KEYS = ("mpc_node_cpu_percent", "cpu_ms_per_answer", "answered_fraction",
                "project_ms_per_answer", "cpu_ratio_to_raw_echo", "cpu_ratio_to_echo",
                "cpu_ratio_to_against")


def summary(runs: list[dict]) -> dict:
    """Min, median and max over ``runs`` of each of :data:`SUMMARY_KEYS` they have, the echoes'
    CPU (``<echo>_cpu_percent``), and ``runs_within_goal``: how many runs kept mpc_node at or
    under :data:`GOAL_PERCENT` of a core."""
    import numpy as np

    def spread(values: list[float]) -> dict:
        return {"min": min(values), "median": float(np.median(values)), "max": max(values)}

    out = {key: spread([r[key] for r in runs]) for key in SUMMARY_KEYS if key in runs[0]}
    for name in REFERENCES:
        if f"reference_{name}" in runs[0]:
            out[f"{name}_cpu_percent"] = spread([r[f"reference_{name}"]["echo_cpu_percent"] for r in runs])
    if "against" in runs[0]:
        out["against_cpu_percent"] = spread([r["against"]["mpc_node_cpu_percent"] for r in runs])
    out["goal_percent"] = GOAL_PERCENT
    out["runs_within_goal"] = sum(r["mpc_node_cpu_percent"] <= GOAL_PERCENT for r in runs)
    out["runs"] = len(runs)
    return out


if __name__ == "__main__":
    sys.exit(main())
