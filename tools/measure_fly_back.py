# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Measure a fly-back tuning run on the realtime plant: odometry continuity, episode starts, aborts.

Runs ``quad-mpc bringup --tune --mode realtime --episode-reset fly_back`` in its own ROS domain,
records ``odom`` in-process, and prints one JSON object:

- ``odom_jumps``: consecutive odometry messages whose position moved further than the vehicle
  can fly in that period (1.5 x the larger of the two speeds x max(stamp difference, dt) + 1 mm):
  0 means no teleport (``stamp_step_jumps``: the same over the stamp difference alone, which
  late, bunched realtime ticks exceed without any teleport);
- ``episodes``, ``start_max_m``, ``start_max_mps``: every episode's t = 0 offset from its start
  pose at rest (the tuner's ``fly_back episode`` log lines);
- ``aborts``, ``abort_reasons``, ``abort_excess`` (per abort), ``abort_excess_max``: envelope
  breaches, why, and the worst relative excess over the envelope of each aborted episode, the
  states after the abort included until the vehicle settled at the start again (0.1 = 10 %:
  the goal is every one <= 0.1); ``abort_state_excess``: the excess of the state that
  triggered each abort (0 for a predicted breach); ``odom_abort_excess``: the same worst
  excess computed here from the recorded odometry (1 s before the abort to the recovery).

The bringup's output streams to ``<out>/bringup.log``, the recorded odometry goes to
``<out>/odom.npz`` (``stamps`` ns, ``states`` (n, 12)). Example:
``python tools/measure_fly_back.py --iterations 19 --steps 30 --max-speed 4 --max-tilt 0.6``.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

from quad_mpc_ros.core.experiments.safety_envelope import DEFAULT_LATENCY, SafetyEnvelope

#: the run's geofence (m), a box around the paper's start and target
GEOFENCE = (-15.0, 15.0)


def _params(path: Path, args: argparse.Namespace) -> None:
    import yaml

    path.write_text(yaml.safe_dump({"/**/fala_tuner": {"ros__parameters": {
        "max_iterations": args.iterations, "episode_steps": args.steps, "settle_time": args.settle_time,
        "plots": False, "episode_timeout": 120.0, "max_attempts": 3, "seed": args.seed,
        "max_speed": args.max_speed, "max_tilt": args.max_tilt,
        "envelope_lookahead": args.lookahead, "envelope_latency": args.latency,
        "geofence_min": [GEOFENCE[0]] * 3, "geofence_max": [GEOFENCE[1]] * 3}}}))


def _record(domain: int, stop: threading.Event, out: list) -> None:
    import rclpy
    from nav_msgs.msg import Odometry

    from quad_mpc_ros.nodes.conversions import odometry_to_state, stamp_to_ns
    from quad_mpc_ros.nodes.qos import TUNER_ODOM_QOS

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("fly_back_probe", context=ctx)

    def on_odom(msg: Odometry) -> None:
        with contextlib.suppress(ValueError):  # unusable odometry: not a position
            out.append((stamp_to_ns(msg.header.stamp), odometry_to_state(msg)))

    node.create_subscription(Odometry, "odom", on_odom, TUNER_ODOM_QOS)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    while not stop.is_set():
        ex.spin_once(timeout_sec=0.05)
    node.destroy_node()
    ctx.try_shutdown()


def odom_abort_excess(odom: list, text: str, envelope: SafetyEnvelope) -> list[float]:
    """Per abort, the worst excess over ``envelope`` of the recorded odometry from 1 s before the
    abort's WARN line to its ``until recovered`` line (the realtime plant stamps wall time, as
    the log does): an independent check of the tuner's own ``worst excess``."""
    stamps = np.array([s for s, _ in odom], dtype=float) * 1e-9
    times = re.findall(r"\[WARN\] \[([0-9.]+)\] \[fala_tuner\]: episode aborted \(.*\); flying back", text)
    ends = re.findall(r"\[INFO\] \[([0-9.]+)\] \[fala_tuner\]: fly_back episode: .* until recovered", text)
    out = []
    for t0, t1 in zip(times, ends, strict=False):
        inside = np.flatnonzero((stamps >= float(t0) - 1.0) & (stamps <= float(t1)))
        out.append(round(max((envelope.worst_excess(odom[k][1]) for k in inside), default=0.0), 4))
    return out


def analyse(odom: list, text: str, period: float = 0.1, envelope: SafetyEnvelope | None = None) -> dict:
    """The numbers of the module docstring from recorded (stamp ns, state) and the log text;
    ``odom_abort_excess`` (:func:`odom_abort_excess`) with the run's ``envelope``."""
    odom = sorted({s: x for s, x in odom}.items())
    jumps, worst, stamp_jumps = 0, 0.0, 0
    for (s0, x0), (s1, x1) in zip(odom, odom[1:], strict=False):
        # the realtime plant integrates one period per timer tick and stamps the tick's wall
        # time: late ticks bunch up, so the flyable distance is over max(stamp step, period)
        dt = (s1 - s0) * 1e-9
        speed = max(np.linalg.norm(x0[6:9]), np.linalg.norm(x1[6:9]))
        reach = 1.5 * speed * max(dt, period) + 1e-3
        d = float(np.linalg.norm(x1[0:3] - x0[0:3]))
        worst = max(worst, d / reach)
        jumps += d > reach
        stamp_jumps += d > 1.5 * speed * dt + 1e-3
    starts = [(float(a), float(b)) for a, b in re.findall(r"start ([0-9.]+) m / ([0-9.]+) m/s off", text)]
    aborts = re.findall(r"aborted at excess ([0-9.a-z]+), worst excess ([0-9.a-z]+) until recovered "
                        r"\((.*)\)$", text, re.MULTILINE)
    excess = [float(w) for _, w, _ in aborts]
    return {"odom_messages": len(odom), "odom_jumps": int(jumps), "stamp_step_jumps": int(stamp_jumps),
            "jump_ratio_max": round(worst, 3),
            "episodes": len(starts), "start_max_m": max((a for a, _ in starts), default=None),
            "start_max_mps": max((b for _, b in starts), default=None),
            "aborts": len(aborts), "abort_reasons": [why for _, _, why in aborts],
            "abort_state_excess": [float(a) for a, _, _ in aborts], "abort_excess": excess,
            "abort_excess_max": max(excess, default=0.0),
            "odom_abort_excess": [] if envelope is None else odom_abort_excess(odom, text, envelope),
            "recovery_failed": "did not bring the vehicle back" in text}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--settle-time", type=float, default=0.5)
    p.add_argument("--max-speed", type=float, default=4.0)
    p.add_argument("--max-tilt", type=float, default=0.6)
    p.add_argument("--lookahead", type=float, default=-1.0, help="envelope_lookahead s (< 0: auto)")
    p.add_argument("--latency", type=float, default=DEFAULT_LATENCY, help="envelope_latency s")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "77")))
    p.add_argument("--out", default="runs/fly_back")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _params(out / "tuner.yaml", args)
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    odom: list = []
    stop = threading.Event()
    rec = threading.Thread(target=_record, args=(args.domain, stop, odom), daemon=True)
    rec.start()
    with open(out / "bringup.log", "w") as log:
        res = subprocess.run([sys.executable, "-m", "quad_mpc_ros.cli", "bringup", "--tune", "--mode",
                              "realtime", "--episode-reset", "fly_back", "--tuner-params",
                              str(out / "tuner.yaml"), "--tune-out", str(out / "tune")], env=env,
                             stdout=log, stderr=subprocess.STDOUT, text=True)
    stop.set()
    rec.join(10)
    text = (out / "bringup.log").read_text()
    if odom:  # for a closer look: stamps (ns) and states (12,)
        np.savez_compressed(out / "odom.npz", stamps=np.array([s for s, _ in odom], dtype=np.int64),
                            states=np.array([x for _, x in odom]))
    envelope = SafetyEnvelope((GEOFENCE[0],) * 3, (GEOFENCE[1],) * 3, max_tilt=args.max_tilt,
                              max_speed=args.max_speed)  # min_altitude and max_rate: the tuner's defaults
    result = {"exit": res.returncode, **analyse(odom, text, envelope=envelope)}
    print(json.dumps(result))
    return 0 if res.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
