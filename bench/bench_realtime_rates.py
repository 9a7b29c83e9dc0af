# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Realtime ROS flights at odometry rates (docs/maths.md §11.4): ``plant_node`` in ``realtime``
mode publishing odometry at ``odom_rate`` (with jitter, drop-out or a gap) and ``mpc_node``
offset-free answering every message, as two processes on a private ROS graph (own
``ROS_DOMAIN_ID``, localhost discovery), on the node (wall) clock.

Per case: ``mpc_node`` (paper-learned weights, dt = 0.1 s, offset-free, target: hover at the
origin) starts first; then the plant, hovering at the origin with a constant 1 N wind force
along x it does not tell the MPC. After ``--settle`` s (d̂ found, the vehicle back at the origin)
this process publishes a setpoint 1 m along x and records ``--seconds`` s: final error (distance
to the setpoint at the end), max tilt after the step, d̂ against the wind (|d̂ − F| / |F|), the
odometry rate achieved, the fraction of its messages answered by a command and the command
latency (a sample's stamp to its command's arrival in this process, p99 and max). The gap case
starts its 0.5 s gap 8 s after the step (in the plant's schedule time). The "late" case (only
when asked for: ``--cases 10,late``) holds each sample back 100 ms (``odom_latency``: five
samples at 50 Hz), a known latency for ``--latency-compensation`` against none.

``--plant rotorpy``: the plant process is tools/rotorpy_driver.py instead (RotorPy's
Hummingbird, its own vehicle data and aerodynamics, ``realtime`` with the same ``odom_*``
parameters, RotorPy integrated over each measured interval) and ``mpc_node`` reads the
parameter file the driver prints (``--mpc-params hummingbird``: the project's vehicle file);
``--integrator`` sets the driver's ``integrator`` (RotorPy's step method: RK23 costs half of
RotorPy's default RK45 per step).
The wind is again a constant world-frame force the MPC is not told (the driver's
``wind_force``), scaled to the vehicle: 1 N x 0.5 kg / 1.79 kg = 0.279 N, the acceleration
(0.56 m/s^2, a 3.2° lean) of 1 N on the project's vehicle, so d̂ is judged against a known force.

``--lockstep``: the same flights in ``lockstep`` instead (the plant steps 1/rate per command,
stamps in simulation time, mpc_node on ``use_sim_time``) at 10, 50, 100 and 250 Hz: the plant's
``dt`` is 1/rate (RotorPy's ``sim_dt`` the in-process flights' rule, bench_odom_rates.py), and
the step and the wind start together (``--settle 0``, as bench_odom_rates.py's flights, which
these should repeat). Independent of the machine's load: no stalls, no lost messages.

``--latency-compensation``: mpc_node plans from the state predicted by each sample's age
(``latency_compensation: true``, its default ``compute_time`` and ``max_latency``), as the README
advises for a vehicle on wall time whose odometry arrives late.

Run: ``python bench/bench_realtime_rates.py [--plant rotorpy] [--lockstep]
[--latency-compensation] [--integrator RK23] [--quick] [--cases 10,50] [--json out.json]``;
prints a markdown table (each row against the 10 Hz = 1/dt row of the same run).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_ros import _domain, _stop  # noqa: E402  (the bench folder's shared helpers)

WIND = (1.0, 0.0, 0.0)
GOAL = (1.0, 0.0, 0.0)
GAP_AFTER_STEP = 8.0
PLANTS = ("project", "rotorpy")
DRIVER = HERE.parent / "tools" / "rotorpy_driver.py"
ROTORPY_VEHICLE = "hummingbird"


@dataclass(frozen=True)
class Case:
    """One flight: its name and the plant's odometry parameters (plant_node's ``odom_*``)."""

    name: str
    plant: dict = field(default_factory=dict)


CASES = {
    "dt": Case("1/dt ticks (odom_rate 0)", {}),
    "10": Case("10 Hz", {"odom_rate": 10.0}),
    "50": Case("50 Hz", {"odom_rate": 50.0}),
    "100": Case("100 Hz", {"odom_rate": 100.0}),
    "250": Case("250 Hz", {"odom_rate": 250.0}),
    "jitter": Case("50 Hz, jitter ±50 %", {"odom_rate": 50.0, "odom_jitter": 0.5, "odom_seed": 1}),
    "dropout": Case("50 Hz, 10 % drop-out", {"odom_rate": 50.0, "odom_dropout": 0.1, "odom_seed": 2}),
    "gap": Case("50 Hz, a 0.5 s gap", {"odom_rate": 50.0, "odom_outage": 0.5}),
    "all": Case("50 Hz, jitter + drop-out + gap", {"odom_rate": 50.0, "odom_jitter": 0.5,
                                                    "odom_dropout": 0.1, "odom_outage": 0.5, "odom_seed": 3}),
    "late": Case("50 Hz, 100 ms late", {"odom_rate": 50.0, "odom_latency": 0.1}),
}
#: The flights run when ``--cases`` is not given: all but "late" (a known latency, for
#: ``--latency-compensation`` against none: ``--cases 10,late``).
DEFAULT_CASES = tuple(k for k in CASES if k != "late")


LOCKSTEP_CASES = ("10", "50", "100", "250")  # the imperfect streams are realtime schedules


def lockstep_params(plant: str, rate: float, seconds: float) -> dict:
    """The plant's parameters for a ``seconds`` s lockstep flight at ``rate`` Hz: dt = 1/rate,
    paused after the last step, each step held until the MPC and the probe read odom."""
    params = {"mode": "lockstep", "dt": 1.0 / rate, "max_steps": round(seconds * rate),
              "min_subscribers": 2}
    if plant == "rotorpy":  # RotorPy steps at 250 Hz or faster, an integer number per period
        params["sim_dt"] = 1.0 / (rate * math.ceil(250.0 / rate))
    return params


def _node_argv(module: str, params: dict, params_file: Path | None = None) -> list[str]:
    """``module`` (a quad_mpc_ros.nodes module, or a script path ending in .py) with ``params``
    (and a parameter file read first) as ``--ros-args``."""
    from quad_mpc_ros.suite import param_literal

    program = [module] if module.endswith(".py") else ["-m", f"quad_mpc_ros.nodes.{module}"]
    argv = [sys.executable, *program, "--ros-args"]
    if params_file is not None:
        argv += ["--params-file", str(params_file)]
    for k, v in params.items():
        argv += ["-p", f"{k}:={param_literal(v)}"]
    return argv


@dataclass(frozen=True)
class PlantSetup:
    """How one plant is flown: its process (program, parameters), the wind force on it (N,
    world frame) and mpc_node's model parameter file (None: mpc_node's defaults, the project's)."""

    program: str
    params: dict
    wind: tuple[float, float, float]
    mpc_params_file: Path | None = None


def wind_for(plant: str) -> tuple[float, float, float]:
    """The wind force (N, along x) on ``plant``: 1 N on the project's vehicle, the same
    acceleration on RotorPy's (module docstring)."""
    if plant == "project":
        return WIND
    from quad_mpc_ros.core.model.params import QuadParams
    from quad_mpc_ros.core.model.vehicle import resolve_vehicle

    scale = resolve_vehicle(ROTORPY_VEHICLE).params().m / QuadParams().m
    return (WIND[0] * scale, WIND[1] * scale, WIND[2] * scale)


def plant_setup(plant: str, logdir: Path, integrator: str | None = None) -> PlantSetup:
    """The :class:`PlantSetup` of ``plant`` (:data:`PLANTS`); for RotorPy the driver writes
    mpc_node's parameter file into ``logdir``; ``integrator``: the driver's (RotorPy's step
    method, default its own). Raises RuntimeError if the driver cannot."""
    wind = wind_for(plant)
    common = {"mode": "realtime", "initial_position": [0.0, 0.0, 0.0], "wind_force": list(wind)}
    if plant == "project":
        return PlantSetup("plant_node", common, wind)
    out = subprocess.run([sys.executable, str(DRIVER), "--mpc-params", ROTORPY_VEHICLE],
                         capture_output=True, text=True, timeout=120)
    if out.returncode != 0:
        raise RuntimeError(f"rotorpy_driver --mpc-params failed: {out.stderr[-400:]}")
    path = logdir / f"{ROTORPY_VEHICLE}_mpc.yaml"
    path.write_text(out.stdout)
    # reliable odometry, as plant_node's (the probe records every message)
    params = {**common, "vehicle": ROTORPY_VEHICLE, "odom_reliable": True}
    if integrator is not None:
        params["integrator"] = integrator
    return PlantSetup(str(DRIVER), params, wind, path)


class Probe:
    """In-process rclpy node: records odometry (stamp ns -> state), commands (stamps) and d̂."""

    def __init__(self) -> None:
        import rclpy
        from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
        from nav_msgs.msg import Odometry

        from quad_mpc_ros import names
        from quad_mpc_ros.nodes import conversions, qos

        self._conv = conversions
        rclpy.init()
        self.node = rclpy.create_node("realtime_rates_probe")
        self.odom: dict[int, np.ndarray] = {}
        self.cmd: dict[int, int] = {}  # command stamp (= its odometry's) -> arrival here (ns)
        self.dist: list[tuple[int, np.ndarray]] = []
        n = self.node
        n.create_subscription(Odometry, names.ODOM, self._on_odom, qos.DEEP_QOS)
        n.create_subscription(WrenchStamped, names.WRENCH,
                              self._on_cmd, qos.DEEP_QOS)
        n.create_subscription(Vector3Stamped, names.DISTURBANCE, lambda m: self.dist.append(
            (conversions.stamp_to_ns(m.header.stamp), np.array([m.vector.x, m.vector.y, m.vector.z]))),
            qos.DEEP_QOS)
        self.setpoint = n.create_publisher(PoseStamped, names.SETPOINT, qos.INPUT_QOS)
        self._pose = PoseStamped

    def _on_cmd(self, msg) -> None:
        self.cmd[self._conv.stamp_to_ns(msg.header.stamp)] = self.now_ns()

    def _on_odom(self, msg) -> None:
        self.odom[self._conv.stamp_to_ns(msg.header.stamp)] = self._conv.odometry_to_state(msg)

    def spin_until(self, predicate, timeout: float, what: str) -> None:
        """Spin until ``predicate()``; RuntimeError naming ``what`` after ``timeout`` s."""
        import rclpy

        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise RuntimeError(f"timed out waiting for {what}")
            rclpy.spin_once(self.node, timeout_sec=0.02)

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def step_to(self, goal: tuple[float, float, float]) -> None:
        msg = self._pose()
        msg.header.frame_id, msg.header.stamp = "world", self.node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = goal
        msg.pose.orientation.w = 1.0
        self.setpoint.publish(msg)

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.shutdown()


def analyse(odom: dict[int, np.ndarray], cmd: Mapping[int, int] | set[int], dist: list, t0_ns: int,
            wind: tuple[float, float, float] = WIND) -> dict:
    """The case's figures from the samples stamped at or after the step ``t0_ns``; d̂ against
    the ``wind`` force (N). ``cmd``: the commands' stamps, or stamp -> arrival (ns, node
    clock), which gives the latency from a sample's stamp to its command's arrival here (an
    upper bound of the plant's: this process's own spin delay included; nan without)."""
    stamps = np.array(sorted(s for s in odom if s >= t0_ns))
    states = np.array([odom[s] for s in stamps])
    tilt = np.arccos(np.clip(np.cos(states[:, 3]) * np.cos(states[:, 4]), -1.0, 1.0))
    h = np.diff(stamps) * 1e-9
    d = [v for s, v in dist if s >= t0_ns]
    d_last = d[-1] if d else np.full(3, math.nan)
    return {"final_error_m": float(np.linalg.norm(states[-1, 0:3] - GOAL)),
            "max_tilt_deg": math.degrees(float(tilt.max())),
            "disturbance": d_last.tolist(),
            "disturbance_rel_error": float(np.linalg.norm(d_last - wind) / np.linalg.norm(wind)),
            "messages": int(len(stamps)), "rate_hz": float(len(h) / h.sum()),
            "interval_p50_ms": 1e3 * float(np.median(h)), "interval_max_ms": 1e3 * float(h.max()),
            "answered": float(len(set(cmd).intersection(stamps.tolist())) / len(stamps)),
            **_latency(cmd, t0_ns)}


def _latency(cmd: Mapping[int, int] | set[int], t0_ns: int) -> dict:
    """p99 and max of (arrival - stamp) (ms) of the commands stamped at or after ``t0_ns``."""
    lat = [a - s for s, a in cmd.items() if s >= t0_ns] if isinstance(cmd, Mapping) else []
    if not lat:
        return {"latency_p99_ms": math.nan, "latency_max_ms": math.nan}
    return {"latency_p99_ms": 1e-6 * float(np.percentile(lat, 99)), "latency_max_ms": 1e-6 * float(max(lat))}


def run_case(case: Case, settle: float, seconds: float, logdir: Path, setup: PlantSetup,
             lockstep: dict | None = None, mpc: Mapping[str, object] | None = None) -> dict:
    """Fly one case (module docstring); the figures of :func:`analyse` plus the case's name.
    ``settle`` 0: the MPC's target is the setpoint from the start (the step and the wind begin
    together, as in bench_odom_rates.py's in-process flights), t = 0 at the first sample.
    ``lockstep``: the plant's lockstep parameters (:func:`lockstep_params`) instead of the
    case's schedule; the flight ends at the plant's last step (``settle`` must be 0).
    ``mpc``: more mpc_node parameters."""
    probe = Probe()
    procs: list[subprocess.Popen] = []
    try:
        target = list(GOAL) + [0.0] if settle == 0.0 else [0.0, 0.0, 0.0, 0.0]
        procs.append(_start(_node_argv("mpc_node", {
            "use_sim_time": lockstep is not None, "offset_free": True, "target": target,
            "publish_path": False, "publish_markers": False, **(mpc or {})}, setup.mpc_params_file),
            logdir / "mpc.log"))
        probe.spin_until(lambda: probe.node.count_subscribers("odom") >= 2, 120, "mpc_node")
        plant = {**setup.params, **(case.plant if lockstep is None else lockstep)}
        if plant.get("odom_outage"):
            plant["odom_outage_at"] = settle + GAP_AFTER_STEP
        procs.append(_start(_node_argv(setup.program, plant), logdir / "plant.log"))
        probe.spin_until(lambda: probe.cmd and probe.odom, 120, "the first odometry and command")
        t0 = _step(probe, settle)
        if lockstep is not None:  # simulation time: until the last step's command (no latency)
            last = lockstep["max_steps"]
            probe.spin_until(lambda: len(probe.cmd) > last, 0.05 * last + 120, "the lockstep flight")
            return {"stream": case.name, **analyse(probe.odom, set(probe.cmd), probe.dist, t0, setup.wind)}
        probe.spin_until(lambda: probe.now_ns() - t0 > seconds * 1e9, seconds + 60, "the flight")
        return {"stream": case.name, **analyse(probe.odom, probe.cmd, probe.dist, t0, setup.wind)}
    finally:
        for p in reversed(procs):
            _stop(p)
        probe.close()


def _step(probe: Probe, settle: float) -> int:
    """Hover ``settle`` s after the first sample, then publish the setpoint; its time (ns).
    ``settle`` 0: the first sample's stamp (the target was the setpoint from the start)."""
    first = min(probe.odom)
    if settle == 0.0:
        return first
    probe.spin_until(lambda: probe.now_ns() - first > settle * 1e9, settle + 60, "settling")
    probe.spin_until(lambda: probe.setpoint.get_subscription_count() > 0, 30, "setpoint reader")
    t0 = probe.now_ns()
    probe.step_to(GOAL)
    return t0


def _start(argv: list[str], log: Path) -> subprocess.Popen:
    with open(log, "w") as fh:  # the child keeps its own descriptor
        return subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT, cwd="/")


def markdown(rows: list[dict]) -> str:
    """The rows as a markdown table against the 10 Hz row (the 1/dt rate)."""
    ref = next((r for r in rows if r["stream"] == CASES["10"].name), rows[0])
    out = ["| odometry | rate achieved | longest interval | answered | command latency p99 / max "
           "| final error | vs 10 Hz | max tilt | vs 10 Hz | d̂ error |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        err, tilt = r["final_error_m"], r["max_tilt_deg"]
        out.append(f"| {r['stream']} | {r['rate_hz']:.1f} Hz | {r['interval_max_ms']:.0f} ms | "
                   f"{100 * r['answered']:.0f} % | "
                   f"{_latency_cell(r)} | "
                   f"{_length(err)} | {_length(err - ref['final_error_m'], '+')} | {tilt:.2f}° | "
                   f"{tilt - ref['max_tilt_deg']:+.2f}° | {100 * r['disturbance_rel_error']:.1f} % |")
    return "\n".join(out)


def _latency_cell(row: dict) -> str:
    """"p99 / max ms" of a realtime row; "—" in lockstep (stamps in simulation time)."""
    p99, top = row.get("latency_p99_ms", math.nan), row.get("latency_max_ms", math.nan)
    return "—" if math.isnan(p99) else f"{p99:.0f} / {top:.0f} ms"


def _length(metres: float, sign: str = "") -> str:
    """A length for the table: µm below 1 mm, mm below 1 m, else m (a lost flight)."""
    for scale, unit in ((1e6, "µm"), (1e3, "mm"), (1.0, "m")):
        if abs(metres) * scale < 1e3 or unit == "m":
            return f"{metres * scale:{sign}.1f} {unit}"
    raise AssertionError("unreachable")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", choices=PLANTS, default="project",
                    help="the plant process: plant_node or tools/rotorpy_driver.py (RotorPy)")
    ap.add_argument("--lockstep", action="store_true", help="lockstep flights at 10-250 Hz "
                    "(the plant's dt 1/rate, simulation time) instead of realtime ones")
    ap.add_argument("--latency-compensation", action="store_true",
                    help="mpc_node with latency_compensation: true (realtime)")
    ap.add_argument("--integrator", help="--plant rotorpy: the driver's integrator (RotorPy's "
                    "step method; default its own, RK45)")
    ap.add_argument("--quick", action="store_true", help="12 s after the step instead of 23 s")
    ap.add_argument("--settle", type=float, default=10.0, help="s of hover in the wind before the step "
                    "(0: the step and the wind from the start)")
    ap.add_argument("--cases", default=",".join(DEFAULT_CASES),
                    help=f"comma-separated of {', '.join(CASES)} (default: all but late)")
    ap.add_argument("--json", help="also write the rows to this file")
    ap.add_argument("--table", help="only print the table of rows written by --json")
    args = ap.parse_args(argv)
    if args.table:
        with open(args.table) as fh:
            print(markdown(json.load(fh)))
        return 0
    from quad_mpc_ros.ros_env import ensure_ament_prefix_path

    sys.path.insert(0, str(HERE.parent / "test"))
    from ros_helpers import set_fastdds_profile  # prompt discovery, as in the tests

    claim = _domain()
    os.environ["ROS_DOMAIN_ID"] = str(claim.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    set_fastdds_profile(os.environ)
    ensure_ament_prefix_path(environ=os.environ)
    logdir = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench_realtime_rates_{os.getpid()}"
    logdir.mkdir(parents=True, exist_ok=True)
    rows = []
    try:
        setup = plant_setup(args.plant, logdir, args.integrator)
        seconds = 12.0 if args.quick else 23.0
        keys = args.cases.split(",")
        if args.lockstep:
            keys = [k for k in keys if k in LOCKSTEP_CASES]
        for key in keys:
            lockstep = (lockstep_params(args.plant, CASES[key].plant["odom_rate"], seconds)
                        if args.lockstep else None)
            row = run_case(CASES[key], 0.0 if args.lockstep else args.settle, seconds, logdir,
                           setup, lockstep, {"latency_compensation": args.latency_compensation})
            print(json.dumps(row), flush=True)
            rows.append(row)
    finally:
        claim.release()
    print(markdown(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
