# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Odometry at any rate (docs/maths.md §11.4): the guidance answering every message of a
10 / 50 / 100 / 250 Hz odometry stream, offset-free, dt = 0.1 s, a 1 m setpoint step and a
constant 1 N wind force; then imperfect 50 Hz streams (+-50 % jitter, 10 % drop-out, a
0.5 s gap). On the project's plant (core.experiments.odometry_rates) and, where RotorPy is
installed, on RotorPy's Hummingbird (quad_mpc_ros.sim.rotorpy_flight).

Run: ``python bench/bench_odom_rates.py [--quick] [--json out.json]``. Prints a markdown table:
final error after 23 s, max tilt, d̂ error against the wind force, each vs the 1/dt case.

``--latency``: instead, the command latency flights: each command takes effect 0-150 ms after
its odometry's stamp, at 10 and 50 Hz, without and with latency compensation (the loop's
``LatencyOptions``: the state predicted over the commands already sent), on the project's
plant with the project's vehicle and with the Hummingbird's vehicle file (config/vehicles),
the wind force scaled to the vehicle's mass (the same acceleration).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace

import numpy as np

from quad_mpc_ros.core.experiments.odometry_rates import RATES, StreamSpec, fly_stream

WIND = (1.0, 0.0, 0.0)


def project_rows(quick: bool) -> list[dict]:
    """One row per rate and per imperfect stream on the project's plant."""
    base = StreamSpec(duration=12.0 if quick else 23.0, wind=WIND)
    cases = [(f"{r:g} Hz", replace(base, rate=r)) for r in RATES]
    cases += [("50 Hz, jitter +-50 %", replace(base, rate=50.0, jitter=0.5)),
              ("50 Hz, 10 % drop-out", replace(base, rate=50.0, dropout=0.1)),
              ("50 Hz, 0.5 s gap", replace(base, rate=50.0, gap=0.5, gap_at=8.0))]
    rows = []
    for name, spec in cases:
        f = fly_stream(spec)
        d_err = float(np.linalg.norm(np.subtract(f.disturbance, WIND)) / np.linalg.norm(WIND))
        rows.append({"plant": "project", "stream": name, "final_error_m": f.final_error,
                     "max_tilt_deg": math.degrees(f.max_tilt), "disturbance_rel_error": d_err,
                     "messages": f.messages, **f.counts})
    return rows


def rotorpy_rows(quick: bool) -> list[dict]:
    """The 1 m step on RotorPy's Hummingbird at each rate (commands held between messages)."""
    try:
        from quad_mpc_ros.core.control.weights import PAPER_LEARNED
        from quad_mpc_ros.sim.rotorpy_flight import CoSimConfig, FlightSpec, fly
        import rotorpy  # noqa: F401  (skip the section without it)
    except ImportError:
        return []
    rows = []
    for r in RATES:
        # RotorPy steps at 250 Hz or faster, an integer number per odometry period
        sim_dt = 1.0 / (r * math.ceil(250.0 / r))
        cfg = CoSimConfig("hummingbird", PAPER_LEARNED, sim_dt=sim_dt, control_period=1.0 / r)
        spec = FlightSpec(f"step at {r:g} Hz", kind="step", duration=12.0 if quick else 23.0)
        res = fly(cfg, spec)
        rows.append({"plant": "rotorpy hummingbird", "stream": f"{r:g} Hz",
                     "final_error_m": float(res.metrics.get("final_error") or math.nan),
                     "max_tilt_deg": math.degrees(float(np.max(res.tilt))), "crashed": res.crashed})
    return rows


LATENCIES = (0.0, 0.05, 0.1, 0.15)  # s, command latency of the --latency flights
LATENCY_VEHICLES = ("qball2", "hummingbird")


def latency_rows(quick: bool) -> list[dict]:
    """The --latency flights (module doc): one row per vehicle, rate, latency and setting."""
    from quad_mpc_ros.core.control.control_loop import LatencyOptions
    from quad_mpc_ros.core.model.vehicle import resolve_vehicle

    rows = []
    for name in LATENCY_VEHICLES:
        params = resolve_vehicle(name).params()
        wind = tuple(w * params.m / resolve_vehicle("qball2").params().m for w in WIND)
        for rate in (10.0, 50.0):
            for lat in LATENCIES:
                spec = StreamSpec(rate=rate, duration=12.0 if quick else 23.0, wind=wind, latency=lat)
                row = {"vehicle": name, "rate_hz": rate, "latency_ms": 1e3 * lat}
                for key, on in (("off", False), ("on", True)):
                    f = fly_stream(spec, params=params, latency=LatencyOptions(enabled=on, max_age=0.2))
                    row[key] = {"final_error_m": f.final_error, "max_tilt_deg": math.degrees(f.max_tilt)}
                rows.append(row)
    return rows


def latency_markdown(rows: list[dict]) -> str:
    """The --latency rows: final error and max tilt without and with compensation."""
    out = ["| vehicle | odometry | latency | final error, off | max tilt, off | final error, on "
           "| max tilt, on |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = [f"{1e3 * r[k]['final_error_m']:.2f} mm | {r[k]['max_tilt_deg']:.1f}°"
                 if r[k]["max_tilt_deg"] < 90.0 else "lost | > 90°" for k in ("off", "on")]
        out.append(f"| {r['vehicle']} | {r['rate_hz']:g} Hz | {r['latency_ms']:.0f} ms | "
                   f"{cells[0]} | {cells[1]} |")
    return "\n".join(out)


def markdown(rows: list[dict]) -> str:
    """The rows as a markdown table, each against its plant's 10 Hz (= 1/dt) row."""
    ref = {r["plant"]: r for r in rows if r["stream"] == "10 Hz"}
    out = ["| plant | stream | final error (mm) | vs 1/dt | max tilt (deg) | vs 1/dt | d̂ error |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        b = ref[r["plant"]]
        d = r.get("disturbance_rel_error")
        out.append(f"| {r['plant']} | {r['stream']} | {1e3 * r['final_error_m']:.2f} | "
                   f"{1e3 * (r['final_error_m'] - b['final_error_m']):+.2f} mm | "
                   f"{r['max_tilt_deg']:.2f} | {r['max_tilt_deg'] - b['max_tilt_deg']:+.2f} | "
                   + (f"{100 * d:.2f} % |" if d is not None else "- |"))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="12 s flights instead of 23 s")
    ap.add_argument("--json", help="also write the rows to this file")
    ap.add_argument("--project-only", action="store_true", help="skip the RotorPy flights")
    ap.add_argument("--latency", action="store_true", help="the command latency flights instead")
    args = ap.parse_args(argv)
    if args.latency:
        rows = latency_rows(args.quick)
        print(latency_markdown(rows))
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(rows, fh, indent=1)
        return 0
    rows = project_rows(args.quick)
    print(markdown(rows), flush=True)
    if not args.project_only:
        rows += rotorpy_rows(args.quick)
        print(markdown(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
