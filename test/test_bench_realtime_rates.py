# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""bench/bench_realtime_rates.py: the figures of a recorded flight (no ROS: synthetic records)."""
from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_realtime_rates.py"


def _load_bench():
    """bench/bench_realtime_rates.py as a module (a script of the bench folder, not a package)."""
    spec = importlib.util.spec_from_file_location("bench_realtime_rates", BENCH)
    assert spec is not None and spec.loader is not None
    module = sys.modules.setdefault("bench_realtime_rates", importlib.util.module_from_spec(spec))
    if not hasattr(module, "main"):
        spec.loader.exec_module(module)  # registered first: its dataclasses look their module up
    return module


bench = _load_bench()


def test_analyse_reads_error_tilt_disturbance_rate_and_answers():
    t0 = 5_000_000_000
    stamps = [t0 - 20_000_000] + [t0 + k * 20_000_000 for k in range(101)]  # 50 Hz, one before the step
    odom = {}
    for k, s in enumerate(stamps):
        x = np.zeros(12)
        x[0] = min(1.0, 0.01 * k)
        if k == 0:
            x[3] = 0.3
        elif k == 40:
            x[3], x[4] = math.radians(3.0), math.radians(4.0)
        odom[s] = x
    odom[stamps[-1]][0:3] = [1.0, 0.003, -0.004]
    cmd = set(stamps[1:91])  # 90 of the 101 samples after the step answered
    dist = [(t0 - 1, np.zeros(3)), (stamps[-1], np.array([0.98, 0.0, 0.0]))]
    r = bench.analyse(odom, cmd, dist, t0)
    assert r["final_error_m"] == pytest.approx(0.005)
    # the sample before the step (0.3 rad roll) is not counted; tilt = acos(cos(phi) cos(theta))
    assert r["max_tilt_deg"] == pytest.approx(math.degrees(math.acos(math.cos(math.radians(3.0))
                                                                      * math.cos(math.radians(4.0)))))
    assert r["disturbance_rel_error"] == pytest.approx(0.02)
    assert r["messages"] == 101 and r["rate_hz"] == pytest.approx(50.0)
    assert r["answered"] == pytest.approx(90 / 101)
    assert math.isnan(r["latency_max_ms"])  # stamps only: no arrival times
    arrivals = {s: s + (7_000_000 if k < 89 else 30_000_000) for k, s in enumerate(sorted(cmd))}
    arrivals[t0 - 20_000_000] = t0 + 10**9  # before the step: not counted
    timed = bench.analyse(odom, arrivals, dist, t0)
    assert timed["answered"] == r["answered"] and timed["latency_max_ms"] == pytest.approx(30.0)
    assert timed["latency_p99_ms"] == pytest.approx(np.percentile([7.0] * 89 + [30.0], 99))
    table = bench.markdown([{"stream": bench.CASES["10"].name, **r}, {"stream": "x", **timed}])
    assert table.count("\n") == 3 and "+0.0 µm" in table


def test_rotorpy_plant_gets_the_same_wind_acceleration_and_the_drivers_mpc_model(tmp_path):
    """--plant rotorpy: the driver as the plant process with a wind force of 1 N's acceleration
    on the project's vehicle, mpc_node reading the parameter file the driver prints."""
    import yaml

    from quad_mpc_ros.core.control.weights import parameter_key
    from quad_mpc_ros.core.model.params import QuadParams

    setup = bench.plant_setup("rotorpy", tmp_path)
    force = np.array(setup.wind)
    assert force[0] / 0.5 == pytest.approx(bench.WIND[0] / QuadParams().m) and not force[1:].any()
    assert setup.params["mode"] == "realtime" and setup.params["wind_force"] == list(setup.wind)
    doc = yaml.safe_load(setup.mpc_params_file.read_text())[parameter_key()]["ros__parameters"]
    assert doc["vehicle.m"] == 0.5 and doc["dt"] == 0.1  # the Hummingbird's vehicle file
    argv = bench._node_argv(setup.program, setup.params, setup.mpc_params_file)
    assert argv[1] == str(bench.DRIVER) and argv[2:4] == ["--ros-args", "--params-file"]
    assert f"wind_force:=[{float(force[0])!r}, 0.0, 0.0]" in argv
    project = bench.plant_setup("project", tmp_path)
    assert project.wind == bench.WIND and project.mpc_params_file is None
    assert bench._node_argv(project.program, {})[1:3] == ["-m", "quad_mpc_ros.nodes.plant_node"]
    # d̂ is judged against the plant's own wind force
    t0 = 0
    odom = {k * 20_000_000: np.zeros(12) for k in range(3)}
    r = bench.analyse(odom, set(odom), [(t0, 1.1 * force)], t0, setup.wind)
    assert r["disturbance_rel_error"] == pytest.approx(0.1)


def test_lockstep_flights_step_the_plant_at_the_rate_and_stop_after_the_flight():
    """--lockstep: the plant's dt is 1/rate, it pauses after ``seconds`` of steps, and RotorPy
    steps at 250 Hz or faster, a whole number per period (bench_odom_rates.py's rule)."""
    assert set(bench.LOCKSTEP_CASES) <= set(bench.CASES)
    assert all(set(bench.CASES[k].plant) == {"odom_rate"} for k in bench.LOCKSTEP_CASES)
    p = bench.lockstep_params("project", 50.0, 23.0)
    assert p == {"mode": "lockstep", "dt": 0.02, "max_steps": 1150, "min_subscribers": 2}
    for rate in (10.0, 50.0, 100.0, 250.0):
        r = bench.lockstep_params("rotorpy", rate, 12.0)
        steps = r["dt"] / r["sim_dt"]
        assert r["sim_dt"] <= 1.0 / 250.0 + 1e-15 and steps == pytest.approx(round(steps))
    row = {"stream": "10 Hz", "final_error_m": 1e-6, "max_tilt_deg": 3.0, "disturbance_rel_error": 0.0,
           "rate_hz": 10.0, "interval_max_ms": 100.0, "answered": 1.0,
           "latency_p99_ms": math.nan, "latency_max_ms": math.nan}
    assert "| — |" in bench.markdown([row]) and "nan" not in bench.markdown([row])


def test_the_late_case_holds_five_samples_back_and_runs_only_when_asked_for():
    """``--cases late``: 100 ms at 50 Hz is five whole samples of the plant's schedule (not a
    latency the sampling would round away); the default table leaves it out."""
    from quad_mpc_ros.core.model.sampling import SamplingSpec

    late = bench.CASES["late"].plant
    assert SamplingSpec(late["odom_rate"], latency=late["odom_latency"]).delay_samples == 5
    assert "late" not in bench.DEFAULT_CASES and set(bench.DEFAULT_CASES) | {"late"} == set(bench.CASES)
