"""``quad-mpc bringup`` / ``quad-mpc demo`` (separate node processes), the launch file and the
ROS install-layout script."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from nav_msgs.msg import Odometry

from quad_mpc_ros.commands import bringup
from quad_mpc_ros.core.episode import run_episode
from quad_mpc_ros.core.weights import PAPER_LEARNED
from quad_mpc_ros.nodes import common
from ros_node_helpers import Collector

# rosbags, the independent reader these tests compare against, comes from pip (rosdep key
# python3-rosbags-pip): an install without it skips those checks with this reason.
NO_ROSBAGS = "rosbags (test dependency, rosdep key python3-rosbags-pip) is not installed"

REPO = Path(__file__).resolve().parent.parent
QUAD_MPC = [sys.executable, "-m", "quad_mpc_ros.cli"]


def _start(ros, args, log):
    """``quad-mpc <args>`` as a subprocess in the test's ROS domain."""
    return subprocess.Popen(QUAD_MPC + list(args), env=ros.env, cwd=ros.workdir,
                            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


@pytest.mark.ros
def test_bringup_in_a_namespace_flies_and_stops_cleanly(ros, tmp_path):
    log = open(tmp_path / "bringup.log", "w+")
    proc = _start(ros, ["bringup", "--duration", "6", "--namespace", "uav1"], log)
    try:
        node = ros.node("probe")
        odom = Collector(node, Odometry, "/uav1/odom")
        odom.wait(ros, lambda c: len(c.messages) >= 20, 60, "odometry on /uav1/odom",
                  lambda: (tmp_path / "bringup.log").read_text())
        # the MPC answers in the namespace: the vehicle moves toward the target (origin)
        states = [common.odometry_to_state(m) for m in odom.messages]
        dist = [float(np.linalg.norm(x[0:3])) for x in states]
        assert dist[-1] <= dist[0] + 1e-9 and dist[-1] < 9.6
        assert proc.wait(timeout=60) == 0, (tmp_path / "bringup.log").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()
    text = (tmp_path / "bringup.log").read_text()
    assert "started plant, mpc in namespace /uav1" in text
    assert "exit codes: plant 0, mpc 0" in text


@pytest.mark.ros
def test_bringup_sigint_stops_every_node(ros, tmp_path):
    log = open(tmp_path / "bringup.log", "w+")
    proc = _start(ros, ["bringup"], log)
    try:
        node = ros.node("probe")
        odom = Collector(node, Odometry, "odom")
        odom.wait(ros, lambda c: len(c.messages) >= 5, 60, "odometry",
                  lambda: (tmp_path / "bringup.log").read_text())
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0, (tmp_path / "bringup.log").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()
    assert "signal SIGINT; exit codes: plant 0, mpc 0" in (tmp_path / "bringup.log").read_text()


@pytest.mark.ros
def test_bringup_reports_a_failing_node(ros, tmp_path):
    bad = tmp_path / "bad_mpc.yaml"
    bad.write_text(yaml.safe_dump({"/**/mpc_guidance": {"ros__parameters": {"q_weights": [1.0, 2.0]}}}))
    res = ros.run(QUAD_MPC + ["bringup", "--duration", "60", "--mpc-params", str(bad)], timeout=90)
    text = res.stdout + res.stderr
    assert res.returncode == 1, text
    assert "mpc exited with code 1" in text and "q_weights" in text


@pytest.mark.ros
def test_bringup_tune_runs_until_the_tuner_finishes(ros, tmp_path):
    params = tmp_path / "tuner.yaml"
    params.write_text(yaml.safe_dump({"/**/fala_tuner": {"ros__parameters": {
        "max_iterations": 2, "episode_steps": 10}}}))
    out = tmp_path / "tune"
    res = ros.run(QUAD_MPC + ["bringup", "--tune", "--tuner-params", str(params), "--tune-out", str(out)],
                  timeout=120)
    text = res.stdout + res.stderr
    assert res.returncode == 0, text
    assert "tuner finished" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["iterations"] == 2 and summary["metadata"]["steps"] == 10


@pytest.mark.ros
def test_demo_flies_the_paper_episode(ros, tmp_path):
    out = tmp_path / "demo"
    res = ros.run(QUAD_MPC + ["demo", "--out", str(out)], timeout=180)
    assert res.returncode == 0, res.stdout + res.stderr
    s = json.loads((out / "summary.json").read_text())
    offline = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r)
    assert s["steps"] == 150
    assert s["cost"] == pytest.approx(offline.cost, rel=1e-6)
    assert s["final_error"] == pytest.approx(offline.final_position_error, rel=1e-6)
    assert s["wall_time_s"] > 0 and s["real_time_factor"] > 0
    assert s["latency_ms"]["p50"] <= s["latency_ms"]["p99"]
    for name in ("fig3_position.png", "fig4_stage_cost.png", "fig5_accumulated_error.png",
                 "fig6_perturbations.png"):
        assert (out / name).stat().st_size > 0
    # the whole flight is in the log, readable by an independent reader (rosbags) ...
    highlevel = pytest.importorskip("rosbags.highlevel", reason=NO_ROSBAGS)

    assert s["mcap"] is not None
    counts: dict[str, int] = {}
    with highlevel.AnyReader([out / "flight.mcap"]) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert counts.get("/odom", 0) >= 151 and counts.get("/cmd/wrench", 0) >= 150
    assert counts.get("/mpc/status", 0) >= 150 and counts.get("/mpc/perturbation", 0) >= 150
    # ... and the report made from the log alone gives the flight's cost
    rep = ros.run(QUAD_MPC + ["report", str(out / "flight.mcap"), "--out", str(out / "report")])
    assert rep.returncode == 0, rep.stdout + rep.stderr
    r = json.loads((out / "report" / "summary.json").read_text())
    assert r["cost"] == pytest.approx(s["cost"], rel=1e-9)
    assert r["odom_messages"] == 151
    print(f"demo: real-time factor {s['real_time_factor']:.1f}, latency p50 "
          f"{s['latency_ms']['p50']:.2f} ms, p99 {s['latency_ms']['p99']:.2f} ms")


def test_node_argv_and_parameter_files(tmp_path):
    argv = bringup.node_argv("mpc", ["a.yaml"], {"q_weights": [1.0, 2.0], "use_sim_time": False}, "/uav2/")
    assert argv[:3] == [sys.executable, "-m", "quad_mpc_ros.nodes.mpc_node"]
    assert argv[3:] == ["--ros-args", "-r", "__ns:=/uav2", "--params-file", "a.yaml",
                        "-p", "q_weights:=[1.0, 2.0]", "-p", "use_sim_time:=false"]
    extra = tmp_path / "t.yaml"
    extra.write_text(yaml.safe_dump({"/**/fala_tuner": {"ros__parameters": {"episode_steps": 42}}}))
    files = bringup.config_files("tuner", [str(extra)])
    assert bringup.parameter_from_files(files, "fala_tuner", "episode_steps", 0) == 42
    assert bringup.parameter_from_files(files[:1], "fala_tuner", "episode_steps", 0) == 150
    with pytest.raises(FileNotFoundError, match="nope.yaml"):
        bringup.config_files("plant", ["nope.yaml"])


def test_config_files_are_ros_parameter_files():
    for node, name in (("plant", "quad_plant"), ("mpc", "mpc_guidance"), ("tuner", "fala_tuner")):
        doc = yaml.safe_load((REPO / "config" / f"{node}.yaml").read_text())
        assert list(doc) == [f"/**/{name}"]
        params = doc[f"/**/{name}"]["ros__parameters"]
        assert "vehicle.m" not in params  # the QBall table lives in core.params only
    mpc = yaml.safe_load((REPO / "config" / "mpc.yaml").read_text())["/**/mpc_guidance"]["ros__parameters"]
    assert mpc["q_weights"] == PAPER_LEARNED.q.tolist()


def test_bringup_rejects_bad_options(capsys):
    from quad_mpc_ros.cli import main

    assert main(["bringup", "--duration", "-1"]) == 1
    assert "--duration" in capsys.readouterr().err
    assert main(["bringup", "--tune", "--mode", "realtime"]) == 1
    assert "lockstep" in capsys.readouterr().err


def test_launch_file_is_valid_python():
    path = REPO / "launch" / "quad_mpc.launch.py"
    code = compile(path.read_text(), str(path), "exec")
    assert "generate_launch_description" in code.co_names


def test_install_ros_layout_script(tmp_path):
    prefix = tmp_path / "prefix"
    (prefix / "bin").mkdir(parents=True)
    for exe in ("plant_node", "mpc_node"):
        f = prefix / "bin" / exe
        f.write_text("#!/bin/sh\necho hi\n")
        f.chmod(0o755)
    for _ in range(2):  # idempotent
        res = subprocess.run(["sh", str(REPO / "tools" / "install_ros_layout.sh"), str(prefix)],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
    lib = prefix / "lib" / "quad_mpc_ros"
    assert sorted(p.name for p in lib.iterdir()) == ["mpc_node", "plant_node"]
    assert os.access(lib / "plant_node", os.X_OK)
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "quad_mpc_ros").is_file()
    assert (prefix / "share" / "quad_mpc_ros" / "config" / "plant.yaml").is_file()
    assert (prefix / "share" / "quad_mpc_ros" / "package.xml").is_file()
