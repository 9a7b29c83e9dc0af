"""Benchmark 4: the ROS lockstep loop (``plant_node`` + ``mpc_node``, separate processes).

The plant (lockstep, paper start, ``max_steps`` = n) and the MPC node (defaults: OSQP,
paper-learned weights, target at the origin) run as two processes on a private ROS graph
(own ``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``). A probe process subscribes
to ``odom`` and ``cmd/wrench`` and stamps each arrival with a monotonic clock:

- latency of step k: arrival of the command stamped k minus arrival of odometry k at the probe
  (the probe's own delivery delay appears in both and cancels to first order): this is the
  odometry -> command path through the MPC node (deserialise, solve, publish);
- real-time factor: n * dt of simulated time over the wall time from odometry 1 to odometry n
  (step 0 is excluded: it waits for discovery).

Environment ``BENCH_ROS_PROFILE=<folder>``: run each node under cProfile, writing
``<folder>/<node>.prof`` (to find where a step's time goes; the figures are then not quotable).

If the nodes cannot be imported or the loop does not run, the result says so
(``available: false`` and the reason) instead of a number.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _probe(n: int, timeout: float) -> dict:
    """Child process: the probe node; waits for odometry n; returns the raw figures."""
    import numpy as np
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    from quad_mpc_ros.nodes.common import CONTROL_QOS

    rclpy.init()
    node = rclpy.create_node("bench_probe")
    t_odom: dict[int, float] = {}
    t_cmd: dict[int, float] = {}

    def ns(stamp) -> int:
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def arrival(times: dict[int, float]):
        return lambda m: times.setdefault(ns(m.header.stamp), time.monotonic())

    node.create_subscription(Odometry, "odom", arrival(t_odom), CONTROL_QOS)
    node.create_subscription(WrenchStamped, "cmd/wrench", arrival(t_cmd), CONTROL_QOS)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    dt_ns = 100_000_000
    end = time.monotonic() + timeout
    # the loop may run (or finish) before this probe is connected: once both publishers are
    # matched, restart the episode with the plant's reset service and measure from step 0
    reset = node.create_client(Trigger, "reset")
    while time.monotonic() < end and not (
        reset.service_is_ready() and node.count_publishers("odom") >= 1
        and node.count_publishers("cmd/wrench") >= 1
    ):
        ex.spin_once(timeout_sec=0.05)
    fut = reset.call_async(Trigger.Request())
    t_odom.clear()
    t_cmd.clear()
    ex.spin_until_future_complete(fut, timeout_sec=max(end - time.monotonic(), 0.1))
    while time.monotonic() < end and (n * dt_ns) not in t_odom:
        ex.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()
    if n * dt_ns not in t_odom:
        return {"available": False, "reason": f"odometry {n} not seen within {timeout} s "
                f"({len(t_odom)} odometry, {len(t_cmd)} commands seen)"}
    lat = [t_cmd[s] - t_odom[s] for s in t_odom if s in t_cmd and s > 0]
    wall = t_odom[n * dt_ns] - t_odom[dt_ns]
    a = np.array(lat) * 1e3
    return {
        "available": True,
        "steps": n,
        "wall_s": wall,
        "real_time_factor": (n - 1) * dt_ns * 1e-9 / wall,
        "latency_ms": {"n": int(a.size), "p50": float(np.percentile(a, 50)),
                       "p99": float(np.percentile(a, 99)), "mean": float(a.mean()),
                       "max": float(a.max())},
    }


def _domain():
    sys.path.insert(0, str(HERE.parent / "test"))
    try:
        from ros_helpers import claim_domain_id  # shares the tests' lock files

        return claim_domain_id()
    except Exception:  # noqa: BLE001 - fall back to a pid-derived id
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


def run(quick: bool = False) -> dict:
    """Run benchmark 4 for each of VARIANTS; returns {"variants": {name: figures}}."""
    out: dict = {"variants": {}}
    for name, params in VARIANTS.items():
        out["variants"][name] = _run_one(quick, params)
        r = out["variants"][name]
        if not r.get("available") and "importable" in r.get("reason", ""):
            return {"variants": {}, "available": False, "reason": r["reason"]}
    return out


def _run_one(quick: bool, mpc_params: list[str]) -> dict:
    """One lockstep run: plant + mpc_node (with ``mpc_params``) + probe."""
    n = 50 if quick else 1000
    try:
        import quad_mpc_ros.nodes.mpc_node  # noqa: F401
        import quad_mpc_ros.nodes.plant_node  # noqa: F401
    except Exception as exc:  # noqa: BLE001 - nodes not there yet / no rclpy
        return {"available": False, "reason": f"nodes not importable: {exc}"}
    from quad_mpc_ros.ros_env import ensure_ament_prefix_path

    claim = _domain()
    env = dict(os.environ)
    ensure_ament_prefix_path(environ=env)
    env["ROS_DOMAIN_ID"] = str(claim.domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    logs = Path(os.environ.get("TMPDIR", "/tmp"))
    procs = []
    try:
        for exe, params in (("plant_node", [f"max_steps:={n}"]), ("mpc_node", mpc_params)):
            prof = os.environ.get("BENCH_ROS_PROFILE")  # folder: cProfile each node into it
            wrap = ["-m", "cProfile", "-o", str(Path(prof) / f"{exe}.prof")] if prof else []
            argv = [sys.executable, *wrap, "-m", f"quad_mpc_ros.nodes.{exe}", "--ros-args"]
            for p in params:
                argv += ["-p", p]
            log = open(logs / f"bench_ros_{exe}_{os.getpid()}.log", "w")
            procs.append((subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT), log))
        child = subprocess.run(
            [sys.executable, str(Path(__file__).resolve()), "--probe", str(n)],
            env=env, capture_output=True, text=True, timeout=120 + n * 0.5,
        )
        if child.returncode != 0:
            return {"available": False, "reason": f"probe failed: {child.stderr[-500:]}"}
        res = json.loads(child.stdout.strip().splitlines()[-1])
    except subprocess.TimeoutExpired:
        res = {"available": False, "reason": "probe timed out"}
    finally:
        for p, log in procs:
            p.terminate()
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            log.close()
        claim.release()
    res["domain_id"] = claim.domain_id
    return res


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--probe":
        print(json.dumps(_probe(int(sys.argv[2]), timeout=60 + int(sys.argv[2]) * 0.3)))
    else:
        print(json.dumps(run(quick=True), indent=1))
