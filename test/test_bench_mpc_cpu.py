# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""bench/bench_mpc_cpu.py and its /proc helpers: the per-thread CPU split, and one short run
of the whole bench (mpc_node and both reference echoes answering a real stream)."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"


def _load(name: str):
    """bench/<name>.py as a module (a script of the bench folder, not a package)."""
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bench_ros = _load("bench_ros")
sys.modules.setdefault("bench_ros", bench_ros)  # what bench_mpc_cpu imports
bench_mpc_cpu = _load("bench_mpc_cpu")
_cpu_s, _thread_cpu_s = bench_ros._cpu_s, bench_ros._thread_cpu_s


def _burn(seconds: float) -> None:
    """Use ``seconds`` of the calling thread's CPU time."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_thread_cpu_splits_the_process_cpu_by_thread_name():
    """Over a window, the threads' figures add up to the process's (as the bench uses them:
    differences; a process's total also keeps the CPU of threads that ended before, which
    earlier tests in this process may have started), the first thread is ``main``, and a busy
    second thread gets its own CPU time (under its OS name, Python's here), not main's."""
    import threading

    pid = os.getpid()
    before, total0 = _thread_cpu_s(pid), _cpu_s([pid])[0]
    worker = threading.Thread(target=_burn, args=(0.3,))
    worker.start()
    _burn(0.2)
    split, total1 = _thread_cpu_s(pid), _cpu_s([pid])[0]  # the burner still runs: it is listed
    worker.join()
    others = {name: t - before.get(name, 0.0) for name, t in split.items() if name != "main"}
    assert split["main"] - before["main"] == pytest.approx(0.2, abs=0.06)  # 10 ms clock ticks
    assert max(others.values()) == pytest.approx(0.2, abs=0.1)  # the burner, so far
    window = sum(t - before.get(name, 0.0) for name, t in split.items())
    assert window == pytest.approx(total1 - total0, abs=0.05)
    assert _thread_cpu_s(2**22 + 12345) == {}  # no such process: nothing, no error


def test_summary_spreads_the_runs_and_counts_those_within_the_goal():
    def run(cpu: float, raw: float) -> dict:
        return {"mpc_node_cpu_percent": cpu, "cpu_ms_per_answer": cpu / 25.0, "answered_fraction": 1.0,
                "project_ms_per_answer": (cpu - raw) / 25.0, "cpu_ratio_to_raw_echo": cpu / raw,
                "reference_raw_echo": {"echo_cpu_percent": raw}}

    s = bench_mpc_cpu.summary([run(23.0, 10.0), run(26.0, 11.0), run(18.0, 9.0)])
    assert s["mpc_node_cpu_percent"] == {"min": 18.0, "median": 23.0, "max": 26.0}
    assert s["raw_echo_cpu_percent"] == {"min": 9.0, "median": 10.0, "max": 11.0}
    assert s["project_ms_per_answer"]["max"] == pytest.approx(0.6)
    assert "echo_cpu_percent" not in s and "cpu_ratio_to_echo" not in s  # not measured: not summed up
    assert (s["runs"], s["runs_within_goal"], s["goal_percent"]) == (3, 2, 25.0)


@pytest.mark.ros
def test_bench_mpc_cpu_prints_the_node_and_both_echoes():
    """A 2 s run at 100 Hz with --reference: every process answered the stream, its threads'
    CPU adds up to its own (10 ms clock ticks, a few threads), and mpc_node, which carries the
    raw echo's bytes and runs the guidance on them, costs more per answer than that echo."""
    out = subprocess.run([sys.executable, str(BENCH / "bench_mpc_cpu.py"), "--rate", "100",
                          "--seconds", "2", "--noise", "0.002", "--reference"],
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    raw = res["reference_raw_echo"]
    for r in (res, res["reference_echo"], raw):
        assert r["sent"] > 150 and r["answered_fraction"] > 0.9
        cpu = r.get("mpc_node_cpu_percent", r.get("echo_cpu_percent"))
        assert "main" in r["threads_cpu_percent"]
        assert sum(r["threads_cpu_percent"].values()) == pytest.approx(cpu, abs=3.0)
    assert res["cpu_ms_per_answer"] > raw["cpu_ms_per_answer"]
    assert res["project_ms_per_answer"] == pytest.approx(res["cpu_ms_per_answer"] - raw["cpu_ms_per_answer"])
    assert res["cpu_ratio_to_raw_echo"] > 1.0


def test_summary_spreads_the_ratio_to_another_checkout():
    runs = [{"mpc_node_cpu_percent": cpu, "cpu_ms_per_answer": cpu / 25.0, "answered_fraction": 1.0,
             "cpu_ratio_to_against": cpu / other, "against": {"mpc_node_cpu_percent": other}}
            for cpu, other in ((20.0, 25.0), (18.0, 20.0))]
    s = bench_mpc_cpu.summary(runs)
    assert s["cpu_ratio_to_against"] == {"min": 0.8, "median": pytest.approx(0.85), "max": 0.9}
    assert s["against_cpu_percent"] == {"min": 20.0, "median": 22.5, "max": 25.0}


@pytest.mark.ros
def test_against_runs_the_other_checkouts_node(tmp_path):
    """--against DIR: the first node is DIR's package (a copy that says so when it starts),
    the second this checkout's, and the ratio of their CPU per answer is printed."""
    import shutil

    root = BENCH.parent
    other = tmp_path / "other"
    shutil.copytree(root / "quad_mpc_ros", other / "quad_mpc_ros",
                    ignore=shutil.ignore_patterns("__pycache__"))
    node = other / "quad_mpc_ros" / "nodes" / "mpc_node.py"
    node.write_text(node.read_text().replace(
        "def main(args: list[str] | None = None) -> int:\n",
        "def main(args: list[str] | None = None) -> int:\n    print('OTHER CHECKOUT', flush=True)\n"))
    logs = tmp_path / "logs"
    logs.mkdir()
    out = subprocess.run([sys.executable, str(BENCH / "bench_mpc_cpu.py"), "--rate", "100",
                          "--seconds", "2", "--against", str(other)],
                         capture_output=True, text=True, timeout=240,
                         env={**os.environ, "TMPDIR": str(logs)})
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["against"]["answered_fraction"] > 0.9 and res["answered_fraction"] > 0.9
    assert res["cpu_ratio_to_against"] == pytest.approx(res["cpu_ms_per_answer"]
                                                        / res["against"]["cpu_ms_per_answer"])
    (against_log,) = logs.glob("bench_mpc_cpu_*_against.log")
    (ours_log,) = logs.glob("bench_mpc_cpu_*_mpc_node.log")
    assert "OTHER CHECKOUT" in against_log.read_text()
    assert "OTHER CHECKOUT" not in ours_log.read_text()
    bad = subprocess.run([sys.executable, str(BENCH / "bench_mpc_cpu.py"), "--against", str(tmp_path)],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "no quad_mpc_ros/nodes/mpc_node.py" in bad.stderr
