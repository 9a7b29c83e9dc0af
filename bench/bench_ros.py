# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Benchmark 4: the ROS lockstep loop (``plant_node`` + ``mpc_node``, separate processes).

The plant (lockstep, paper start, ``max_steps`` = n, ``autostart`` false) and the MPC node
(defaults: DAQP, paper-learned weights, target at the origin) run as two processes on a private
ROS graph (own ``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``). A probe process
subscribes to ``odom`` and ``cmd/wrench``; once both nodes are connected it calls the plant's
``reset``, which starts the one measured episode (so no message of an earlier episode mixes in).
Every message is timed by its DDS *source timestamp* (the writer's system clock when the node
published it; all processes share the clock), so the figures do not depend on when the probe
itself gets a core:

- latency of step k: source time of the command stamped k minus source time of odometry k:
  the odometry -> command path through the MPC node (delivery, deserialise, convert, solve,
  publish);
- real-time factor: (n - 1) dt of simulated time over the source-time span from odometry 1 to
  odometry n (step 0 is excluded: it may wait for discovery);
- CPU time per step of each node process (``/proc``, user + system over the episode): on a
  loaded machine the figure that depends least on what else runs.

The probe's own arrival times give the same two figures as seen by a subscriber
(``arrival_latency_ms``, ``arrival_real_time_factor``), for reference.

Side by side: ``python bench/bench_ros.py --steps 1000 --repeat 3 --baseline DIR`` runs, for
each variant and repetition, the node code found in ``DIR`` (a folder holding another copy of the
``quad_mpc_ros`` package, put first on ``PYTHONPATH``; e.g. a copy of the tree before a change)
and the working tree alternately, and prints both with the medians over repetitions.

Environment ``BENCH_ROS_PROFILE=<folder>``: run each node under cProfile, writing
``<folder>/<node>.prof`` (to find where a step's time goes; the figures are then not quotable).

If the nodes cannot be imported or the loop does not run, the result says so
(``available: false`` and the reason) instead of a number.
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
DT_NS = 100_000_000


def _stats_ms(values_s) -> dict:
    """n, p50, p99, mean, max (ms) of durations in seconds."""
    import numpy as np

    a = np.asarray(values_s, dtype=float) * 1e3
    if a.size == 0:
        return {"n": 0}
    return {"n": int(a.size), "p50": float(np.percentile(a, 50)),
            "p99": float(np.percentile(a, 99)), "mean": float(a.mean()), "max": float(a.max())}


def _stat_cpu_s(stat: Path) -> tuple[str, float]:
    """(name, user + system CPU time (s)) of a /proc ``stat`` file, a process's or a thread's.
    Raises OSError (gone), IndexError or ValueError (unreadable)."""
    head, tail = stat.read_text().rsplit(")", 1)
    f = tail.split()
    return head.split("(", 1)[1], (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def _cpu_s(pids: list[int]) -> list[float]:
    """User + system CPU time (s) used so far by each process (Linux /proc; NaN if unknown)."""
    out = []
    for pid in pids:
        try:
            out.append(_stat_cpu_s(Path(f"/proc/{pid}/stat"))[1])
        except (OSError, IndexError, ValueError):
            out.append(float("nan"))
    return out


def _thread_cpu_s(pid: int) -> dict[str, float]:
    """User + system CPU time (s) used so far by each thread of process ``pid``, summed by
    thread name, the process's own first thread as ``main`` (Linux /proc; empty if unknown):
    where a node's CPU goes, its Python callbacks (``main``) or the middleware's threads."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            name, cpu = _stat_cpu_s(task / "stat")
        except (OSError, IndexError, ValueError):
            continue  # a thread that ended meanwhile
        name = "main" if task.name == str(pid) else name
        out[name] = out.get(name, 0.0) + cpu
    return out


def _probe(n: int, timeout: float, pids: list[int] | None = None) -> dict:
    """Child process: the probe node; waits for odometry n; returns the raw figures.

    ``pids``: plant and MPC node processes, whose CPU time over the episode is reported
    (``cpu_ms_per_step``: CPU time per step, insensitive to how loaded the machine is).
    """
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    from quad_mpc_ros.nodes.qos import CONTROL_QOS

    rclpy.init()
    node = rclpy.create_node("bench_probe")
    # stamp (ns) -> (source time (s, system clock), arrival time (s, monotonic)); first one kept
    odom: dict[int, tuple[float, float]] = {}
    cmd: dict[int, tuple[float, float]] = {}
    recording = [False]

    def arrival(times: dict):
        def cb(m, info) -> None:
            if recording[0]:
                s = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                times.setdefault(s, (info["source_timestamp"] * 1e-9, time.monotonic()))
        return cb

    node.create_subscription(Odometry, "odom", arrival(odom), CONTROL_QOS)
    node.create_subscription(WrenchStamped, "cmd/wrench", arrival(cmd), CONTROL_QOS)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    end = time.monotonic() + timeout
    # the plant has autostart false: once the controller and the plant are matched with this
    # probe, start the episode with the plant's reset service and measure from step 0
    reset = node.create_client(Trigger, "reset")
    while time.monotonic() < end and not (
        reset.service_is_ready() and node.count_publishers("odom") >= 1
        and node.count_publishers("cmd/wrench") >= 1 and node.count_subscribers("odom") >= 2
        and node.count_subscribers("cmd/wrench") >= 1
    ):
        ex.spin_once(timeout_sec=0.05)
    recording[0] = True
    cpu0 = _cpu_s(pids or [])
    fut = reset.call_async(Trigger.Request())
    ex.spin_until_future_complete(fut, timeout_sec=max(end - time.monotonic(), 0.1))
    while time.monotonic() < end and (n * DT_NS) not in odom:
        ex.spin_once(timeout_sec=0.1)
    cpu = [(b - a) * 1e3 / n for a, b in zip(cpu0, _cpu_s(pids or []), strict=True)]
    node.destroy_node()
    rclpy.try_shutdown()
    if n * DT_NS not in odom:
        return {"available": False, "reason": f"odometry {n} not seen within {timeout} s "
                f"({len(odom)} odometry, {len(cmd)} commands seen)"}
    steps = [s for s in odom if s in cmd and s > 0]
    sim = (n - 1) * DT_NS * 1e-9
    wall = odom[n * DT_NS][0] - odom[DT_NS][0]
    wall_arrival = odom[n * DT_NS][1] - odom[DT_NS][1]
    return {
        "available": True,
        "steps": n,
        "wall_s": wall,
        "real_time_factor": sim / wall,
        "latency_ms": _stats_ms([cmd[s][0] - odom[s][0] for s in steps]),
        "arrival_real_time_factor": sim / wall_arrival,
        "arrival_latency_ms": _stats_ms([cmd[s][1] - odom[s][1] for s in steps]),
        "cpu_ms_per_step": dict(zip(("plant_node", "mpc_node"), cpu, strict=False))  # no pids: none,
    }


#: Executors the bare ping-pong can run with (``--executor``): rclpy's default, the C++
#: EventsExecutor (rclpy.experimental), and a hand-written loop around one reused wait set.
PINGPONG_EXECUTORS = ("single", "events", "waitset")


def _qos():
    """The control topics' QoS of the project (reliable, keep last 100), or the same literal."""
    try:
        from quad_mpc_ros.nodes.qos import CONTROL_QOS

        return CONTROL_QOS
    except Exception:  # nodes module rewritten: the same profile by hand
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


class _WaitSetLoop:
    """A minimal executor: one rcl wait set built once for the given subscriptions and reused
    every iteration (no per-spin rebuild of the entity list, no tasks, no futures).

    ``spin_once(timeout_s)`` waits once and runs the callback of every subscription with a
    message ready (taking all queued messages)."""

    def __init__(self, node, subs) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        self._rclpy = _rclpy
        self.subs = list(subs)
        self.ctx = node.context
        self.ws = _rclpy.WaitSet(len(self.subs), 0, 0, 0, 0, 0, self.ctx.handle)

    def spin_once(self, timeout_s: float) -> None:
        ws = self.ws
        ws.clear_entities()
        for s in self.subs:
            ws.add_subscription(s.handle)
        ws.wait(int(timeout_s * 1e9))
        for i, s in enumerate(self.subs):
            if ws.is_ready("subscription", i):
                while True:
                    got = s.handle.take_message(s.msg_type, s.raw)
                    if got is None:
                        break
                    s.callback(got[0])


def _make_spinner(kind: str, node, subs):
    """(spin_once(timeout_s), close()) for executor ``kind`` (PINGPONG_EXECUTORS)."""
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        ex = SingleThreadedExecutor()
        ex.add_node(node)
        return (lambda t: ex.spin_once(timeout_sec=t)), ex.shutdown
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor

        ex = EventsExecutor()
        ex.add_node(node)
        return (lambda t: ex.spin_once(timeout_sec=t)), ex.shutdown
    if kind == "waitset":
        loop = _WaitSetLoop(node, subs)
        return loop.spin_once, (lambda: None)
    raise ValueError(f"executor must be one of {PINGPONG_EXECUTORS}, got {kind!r}")


def _pp_echo(kind: str, timeout: float, node_qos: bool = False, raw: bool = False) -> None:
    """Child process: answers every Odometry on ``odom`` with a WrenchStamped (same stamp) on
    ``cmd/wrench`` - the MPC node's messages with no work in between. Ends on ``pp_stop``.
    ``node_qos``: mpc_node's own odometry and command QoS (best-effort odometry, depth 5).
    ``raw``: mpc_node's own message path, serialised bytes in and out (a raw subscription; the
    answer is the CDR of a WrenchStamped with the odometry's stamp bytes), no message objects."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Empty

    rclpy.init()
    node = rclpy.create_node("pp_echo")
    odom_qos = cmd_qos = _qos()
    if node_qos:
        from quad_mpc_ros.nodes import qos

        odom_qos, cmd_qos = qos.ODOM_SUB_QOS, qos.COMMAND_QOS
    pub = node.create_publisher(WrenchStamped, "cmd/wrench", cmd_qos)
    out = WrenchStamped()
    stop = [False]

    def on_odom(m: Odometry) -> None:
        out.header.stamp = m.header.stamp
        out.wrench.force.z = m.pose.pose.position.z  # depends on the input, as a command does
        pub.publish(out)

    cdr = serialize_message(out)  # plain CDR: 4 bytes of encapsulation, then the stamp (8)

    def on_odom_raw(data: bytes) -> None:
        pub.publish(cdr[:4] + data[4:12] + cdr[12:])  # the odometry's stamp

    subs = [node.create_subscription(Odometry, "odom", on_odom_raw if raw else on_odom, odom_qos, raw=raw),
            node.create_subscription(Empty, "pp_stop", lambda _m: stop.__setitem__(0, True), 10)]
    spin, close = _make_spinner(kind, node, subs)
    end = time.monotonic() + timeout
    while not stop[0] and time.monotonic() < end:
        spin(0.2)
    close()
    node.destroy_node()
    rclpy.try_shutdown()


def _pp_driver(n: int, kind: str, timeout: float, pids: list[int] | None = None) -> dict:
    """Child process: the plant's side of a bare lockstep ping-pong: publish Odometry k, wait
    for WrenchStamped k, repeat ``n`` times; round trip per step and CPU per step of both."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Empty

    rclpy.init()
    node = rclpy.create_node("pp_driver")
    pub = node.create_publisher(Odometry, "odom", _qos())
    stop_pub = node.create_publisher(Empty, "pp_stop", 10)
    got = [-1]

    def on_cmd(m: WrenchStamped) -> None:
        got[0] = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

    subs = [node.create_subscription(WrenchStamped, "cmd/wrench", on_cmd, _qos())]
    spin, close = _make_spinner(kind, node, subs)
    end = time.monotonic() + timeout
    while time.monotonic() < end and not (pub.get_subscription_count() >= 1
                                          and subs[0].get_publisher_count() >= 1):
        spin(0.05)
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = "world", "base_link"

    def one(k: int) -> bool:
        ns = k * DT_NS
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.pose.pose.position.z = -6.5 + 1e-3 * k
        pub.publish(msg)
        while got[0] != ns:
            if time.monotonic() > end:
                return False
            spin(1.0)
        return True

    ok = all(one(k) for k in range(3))  # warm-up (the first exchange may wait for discovery)
    rtt = []
    cpu0 = _cpu_s([os.getpid(), *(pids or [])])
    t_start = time.perf_counter()
    for k in range(3, 3 + n):
        if not ok:
            break
        t0 = time.perf_counter()
        ok = one(k)
        rtt.append(time.perf_counter() - t0)
    wall = time.perf_counter() - t_start
    cpu = [(b - a) * 1e3 / max(n, 1) for a, b in zip(cpu0, _cpu_s([os.getpid(), *(pids or [])]), strict=True)]
    for _ in range(3):
        stop_pub.publish(Empty())
        spin(0.01)
    close()
    node.destroy_node()
    rclpy.try_shutdown()
    if not ok:
        return {"available": False, "reason": f"ping-pong ({kind}) stalled after {len(rtt)} of {n}"}
    return {"available": True, "executor": kind, "steps": n, "wall_s": wall,
            "step_ms_mean": wall * 1e3 / n, "round_trip_ms": _stats_ms(rtt),
            "cpu_ms_per_step": dict(zip(("driver", "echo"), cpu, strict=False))}  # no pids: driver only


def run_pingpong(n: int, kind: str = "single", driver_kind: str | None = None) -> dict:
    """One bare ping-pong of ``n`` exchanges between two fresh processes on a private graph
    (echo with executor ``kind``, driver with ``driver_kind``, default the same)."""
    claim = _domain()
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(claim.domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    me = str(Path(__file__).resolve())
    echo = subprocess.Popen([sys.executable, me, "--pp-echo", kind, str(60 + n * 0.05)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        child = subprocess.run([sys.executable, me, "--pp-driver", str(n), driver_kind or kind,
                                str(echo.pid)], env=env, capture_output=True, text=True,
                               timeout=90 + n * 0.05)
        if child.returncode != 0:
            return {"available": False, "reason": f"driver failed: {child.stderr[-400:]}"}
        res = json.loads(child.stdout.strip().splitlines()[-1])
    except subprocess.TimeoutExpired:
        res = {"available": False, "reason": "ping-pong timed out"}
    finally:
        try:
            echo.wait(timeout=10)
        except subprocess.TimeoutExpired:
            echo.terminate()
            echo.wait(timeout=10)
        claim.release()
    res["echo_executor"] = kind
    return res


def _stop(proc: subprocess.Popen, timeout: float = 15.0) -> None:
    """Terminate a child process and reap it (killed if it has not ended after ``timeout`` s)."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _domain():
    sys.path.insert(0, str(HERE.parent / "test"))
    try:
        from ros_helpers import claim_domain_id  # shares the tests' lock files

        return claim_domain_id()
    except Exception:  # fall back to a pid-derived id
        class _Claim:
            domain_id = 1 + (os.getpid() * 7) % 101

            def release(self) -> None:
                pass

        return _Claim()
    finally:
        sys.path.pop(0)


#: mpc_node parameter sets measured (side by side, alternated): as shipped, and with the
#: monitoring outputs (predicted path, perturbation) off, to show what they cost.
VARIANTS = {"defaults": [], "no_path_no_perturbation": ["publish_path:=false",
                                                         "publish_perturbation:=false"]}


def run(quick: bool = False, steps: int | None = None, repeat: int | None = None,
        baseline: str | None = None, executors: tuple[str, ...] = ("single",)) -> dict:
    """Run benchmark 4 for each of VARIANTS and the bare ping-pong, alternated; returns
    {"variants": {name: figures}, "pingpong": {executor: figures}, "ratios": {...}}.

    ``steps``: episode length (default 1000, 50 if ``quick``); ``repeat``: rounds (default 3,
    1 if ``quick``; the figures are the medians, every run is kept under ``runs``);
    ``baseline``: also run the package copy in that folder, alternately, as ``<variant>@baseline``.
    Per round: ping-pong (each of PINGPONG_EXECUTORS), then each variant, so the project's loop
    and its transport limit are measured side by side. ``executors``: also spin the unchanged
    nodes with these executors ("events": ros_executor_node.py), as ``<variant>@<executor>``.
    """
    n = steps if steps is not None else (50 if quick else 1000)
    repeat = repeat if repeat is not None else (1 if quick else 3)
    codes = [("", None)] + ([("@baseline", baseline)] if baseline else [])
    runs: dict[str, list[dict]] = {}
    pp: dict[str, list[dict]] = {}
    for _ in range(repeat):
        for kind in PINGPONG_EXECUTORS:
            pp.setdefault(kind, []).append(run_pingpong(n, kind))
        for name, params in VARIANTS.items():
            for suffix, path in codes:
                for ex in executors:
                    r = _run_one(n, params, path, executor=ex)
                    if not r.get("available") and "importable" in r.get("reason", ""):
                        return {"variants": {}, "available": False, "reason": r["reason"]}
                    tag = "" if ex == "single" else f"@{ex}"
                    runs.setdefault(name + suffix + tag, []).append(r)
    out = {"variants": {k: _median_of(v) for k, v in runs.items()},
           "pingpong": {k: _median_pp(v) for k, v in pp.items()}}
    out["ratios"] = _ratios(out)
    return out


def _median_pp(runs: list[dict]) -> dict:
    """Medians of the ping-pong figures over rounds (every run kept under ``runs``)."""
    import numpy as np

    ok = [r for r in runs if r.get("available")]
    if not ok:
        return runs[-1]
    out = dict(ok[0])
    out["step_ms_mean"] = float(np.median([r["step_ms_mean"] for r in ok]))
    out["round_trip_ms"] = {k: float(np.median([r["round_trip_ms"][k] for r in ok]))
                            for k in ("p50", "p99", "mean", "max")}
    out["cpu_ms_per_step"] = {k: float(np.median([r["cpu_ms_per_step"][k] for r in ok]))
                              for k in ok[0]["cpu_ms_per_step"]}
    out["runs"] = runs
    return out


def _ratios(res: dict) -> dict:
    """Project lockstep step (wall per simulated step) over the bare ping-pong's (mean)."""
    out = {}
    ref = res["pingpong"].get("single", {})
    for name, r in res["variants"].items():
        if r.get("available") and ref.get("available"):
            step_ms = DT_NS * 1e-6 / r["real_time_factor"]
            out[f"lockstep_{name}_over_pingpong_single"] = step_ms / ref["step_ms_mean"]
            # CPU per step of both processes: the figure least sensitive to the machine's load
            # (under load the ping-pong's wall time inflates more than the loop's)
            cpu = sum(r.get("cpu_ms_per_step", {}).values())
            cpu_ref = sum(ref.get("cpu_ms_per_step", {}).values())
            if cpu > 0 and cpu_ref > 0:
                out[f"cpu_{name}_over_pingpong_single_cpu"] = cpu / cpu_ref
    return out


def _median_of(runs: list[dict]) -> dict:
    """Medians of the figures over repeated runs (all runs kept under ``runs`` if > 1)."""
    import numpy as np

    ok = [r for r in runs if r.get("available")]
    if not ok:
        return runs[-1]
    out = dict(ok[0])
    for key in ("wall_s", "real_time_factor", "arrival_real_time_factor"):
        out[key] = float(np.median([r[key] for r in ok]))
    for key in ("latency_ms", "arrival_latency_ms", "cpu_ms_per_step"):
        out[key] = {k: (float(np.median([r[key][k] for r in ok])) if k != "n" else
                        int(sum(r[key][k] for r in ok))) for k in ok[0].get(key, {})}
    if len(runs) > 1:
        out["runs"] = runs
    return out


def _run_one(n: int, mpc_params: list[str], code: str | None = None,
             executor: str | None = None) -> dict:
    """One lockstep episode of ``n`` steps: plant + mpc_node (with ``mpc_params``) + probe.

    ``code``: a folder holding the ``quad_mpc_ros`` package to run instead of the installed one;
    ``executor``: "events" spins both unchanged nodes with rclpy's EventsExecutor
    (``ros_executor_node.py``), None / "single" with their own SingleThreadedExecutor.
    """
    try:
        import quad_mpc_ros.nodes.mpc_node
        import quad_mpc_ros.nodes.plant_node  # noqa: F401
    except Exception as exc:  # nodes not there yet / no rclpy
        return {"available": False, "reason": f"nodes not importable: {exc}"}
    from quad_mpc_ros.ros_env import ensure_ament_prefix_path

    claim = _domain()
    env = dict(os.environ)
    ensure_ament_prefix_path(environ=env)
    env["ROS_DOMAIN_ID"] = str(claim.domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if code:
        env["PYTHONPATH"] = os.pathsep.join([str(Path(code).resolve())]
                                            + [p for p in [env.get("PYTHONPATH")] if p])
    logs = Path(os.environ.get("TMPDIR", "/tmp"))
    procs = []
    try:
        for exe, params in (("plant_node", [f"max_steps:={n}", "autostart:=false"]),
                            ("mpc_node", mpc_params)):
            prof = os.environ.get("BENCH_ROS_PROFILE")  # folder: cProfile each node into it
            wrap = ["-m", "cProfile", "-o", str(Path(prof) / f"{exe}.prof")] if prof else []
            argv = [sys.executable, *wrap, "-m", f"quad_mpc_ros.nodes.{exe}", "--ros-args"]
            if executor and executor != "single":
                argv = [sys.executable, *wrap, str(HERE / "ros_executor_node.py"),
                        exe.replace("_node", ""), executor, "--ros-args"]
            for p in params:
                argv += ["-p", p]
            log = open(logs / f"bench_ros_{exe}_{os.getpid()}.log", "w")  # noqa: SIM115 (outlives this block: closed with its process in the finally below)
            # cwd outside any source tree: ``python -m`` puts the cwd before PYTHONPATH, which
            # would run the tree the bench was started from instead of ``code``
            procs.append((subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                                           cwd=logs), log))
        child = subprocess.run(
            [sys.executable, str(Path(__file__).resolve()), "--probe", str(n),
             *(str(p.pid) for p, _ in procs)],
            env=env, capture_output=True, text=True, timeout=120 + n * 0.5,
        )
        if child.returncode != 0:
            return {"available": False, "reason": f"probe failed: {child.stderr[-500:]}"}
        res = json.loads(child.stdout.strip().splitlines()[-1])
    except subprocess.TimeoutExpired:
        res = {"available": False, "reason": "probe timed out"}
    finally:
        for p, log in procs:
            _stop(p)
            log.close()
        claim.release()
    res["domain_id"] = claim.domain_id
    res["executor"] = executor or "single"
    if code:
        res["code"] = str(code)
    return res


def table(result: dict) -> str:
    """A markdown table of the variants of one :func:`run` result."""
    rows = ["| variant | real-time factor | latency p50 (ms) | latency p99 (ms) "
            "| CPU ms/step plant, mpc | runs |", "|---|---|---|---|---|---|"]
    for name, r in result.get("variants", {}).items():
        if not r.get("available"):
            rows.append(f"| {name} | n/a: {r.get('reason', '')} | | | |")
            continue
        lat = r["latency_ms"]
        cpu = r.get("cpu_ms_per_step", {})
        rows.append(f"| {name} | {r['real_time_factor']:.1f}x | {lat['p50']:.2f} | "
                    f"{lat['p99']:.2f} | {cpu.get('plant_node', float('nan')):.2f}, "
                    f"{cpu.get('mpc_node', float('nan')):.2f} | {len(r.get('runs', [r]))} |")
    for kind, r in result.get("pingpong", {}).items():
        if not r.get("available"):
            rows.append(f"| bare ping-pong ({kind}) | n/a: {r.get('reason', '')} | | | |")
            continue
        rt, cpu = r["round_trip_ms"], r["cpu_ms_per_step"]
        rows.append(f"| bare ping-pong ({kind}) | {DT_NS * 1e-6 / r['step_ms_mean']:.1f}x | "
                    f"{rt['p50']:.2f} | {rt['p99']:.2f} | {cpu['driver']:.2f}, {cpu['echo']:.2f} | "
                    f"{len(r.get('runs', [r]))} |")
    for k, v in result.get("ratios", {}).items():
        rows.append(f"| {k} | {v:.2f}x | | | | |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    """CLI: see the module docstring."""
    ap = argparse.ArgumentParser(description="ROS lockstep benchmark (side by side)")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--pingpong", default=None, metavar="EXECUTOR",
                    help=f"only the bare ping-pong with this executor ({', '.join(PINGPONG_EXECUTORS)})")
    ap.add_argument("--baseline", default=None, help="folder holding a quad_mpc_ros copy")
    ap.add_argument("--json", default=None, help="also write the result here")
    ap.add_argument("--executors", default="single",
                    help="comma list: spin the nodes with these executors too (single, events)")
    a = ap.parse_args(argv)
    if a.pingpong:
        res = {"pingpong": {a.pingpong: _median_pp([run_pingpong(a.steps, a.pingpong)
                                                   for _ in range(a.repeat)])}}
        print(json.dumps(res, indent=1))
        return 0
    res = run(steps=a.steps, repeat=a.repeat, baseline=a.baseline,
              executors=tuple(e.strip() for e in a.executors.split(",") if e.strip()))
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
    print(table(res))
    return 0


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--pp-echo":
        _pp_echo(sys.argv[2], float(sys.argv[3]), node_qos="node-qos" in sys.argv[4:],
                 raw="raw" in sys.argv[4:])
    elif len(sys.argv) >= 3 and sys.argv[1] == "--pp-driver":
        print(json.dumps(_pp_driver(int(sys.argv[2]), sys.argv[3], timeout=60 + int(sys.argv[2]) * 0.05,
                                    pids=[int(a) for a in sys.argv[4:]])))
    elif len(sys.argv) >= 3 and sys.argv[1] == "--probe":
        print(json.dumps(_probe(int(sys.argv[2]), timeout=60 + int(sys.argv[2]) * 0.3,
                                pids=[int(a) for a in sys.argv[3:]])))
    else:
        sys.exit(main())
