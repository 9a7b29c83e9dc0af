"""Smoke test of ``bench/run_all.py --quick``: it runs and writes well-formed results.

No timing assertions (speed is reported by the benchmarks, as side-by-side ratios). The ROS
benchmark is left out here (it starts node processes; the ROS tests cover the nodes).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

# The MPC benchmark compares against a CVXPY formulation: a benchmark-only dependency
# (requirements-test.txt) that a ROS install from package.xml does not have.
pytest.importorskip("cvxpy", reason="cvxpy (benchmark-only, requirements-test.txt) is not installed")

RUN_ALL = Path(__file__).resolve().parents[1] / "bench" / "run_all.py"


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory) -> tuple[dict, str, str]:
    out = tmp_path_factory.mktemp("bench")
    proc = subprocess.run(
        [sys.executable, str(RUN_ALL), "--quick", "--out", str(out),
         "--only", "mpc,episode,tuning"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    return results, (out / "RESULTS.md").read_text(encoding="utf-8"), proc.stdout


def _is_stats(d: dict) -> bool:
    return d["n"] > 0 and 0 <= d["min_us"] <= d["p50_us"] <= d["p99_us"] <= d["max_us"]


def test_machine_info_and_markdown(quick_results):
    results, md, stdout = quick_results
    m = results["machine"]
    assert m["nproc"] >= 1 and m["python"] and m["date_utc"]
    assert m["versions"]["numpy"] and m["versions"]["osqp"]
    assert results["quick"] is True
    assert "| metric | value | target | met |" in md
    assert md.strip() in stdout  # the table is printed as well


def test_mpc_benchmark_structure(quick_results):
    mpc = quick_results[0]["mpc"]
    assert set(mpc["scenarios"]) == {"paper_learned", "aggressive"}
    for s in mpc["scenarios"].values():
        assert s["closed_form_steps"] + s["qp_steps"] <= s["states"]
        for key in ("mpc_solve_osqp", "mpc_solve_daqp", "cvxpy_osqp", "osqp", "daqp"):
            assert _is_stats(s["all_steps"][key]), key
        # the same solution from every formulation and solver that is meant to be exact
        for key in ("cvxpy_osqp", "osqp", "daqp", "mpc_solve_daqp"):
            assert s["inputs_agree"][key], (key, s["max_input_deviation_vs_mpc"][key])
        assert s["ratios"]["cvxpy_over_mpc_mean"] > 0
    assert mpc["scenarios"]["aggressive"]["qp_steps"] > 0  # bounds are active there


def test_episode_and_tuning_structure(quick_results):
    results = quick_results[0]
    ep = results["episode"]
    assert _is_stats(ep["plant_step"]) and _is_stats(ep["mpc_build"])
    for e in ep["episodes"].values():
        assert _is_stats(e["time"]) and e["steps"] == 150
        split = e["split_fraction"]
        keys = ("qp", "plant", "closed_form", "mpc_solve_other", "mpc_build", "rest")
        parts = [split[k] for k in keys]
        assert all(p >= 0 for p in parts) and sum(parts) == pytest.approx(1.0, abs=0.05)
    tu = results["tuning"]
    assert tu["available"] and tu["iterations"] == tu["max_iterations"] == 5
    assert 1 <= tu["episodes_flown"] <= tu["iterations"] + 1
