# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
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
from ros_node_helpers import Collector

from quad_mpc_ros.commands import bringup
from quad_mpc_ros.core.experiments.episode import run_episode
from quad_mpc_ros.core.control.mpc_config import mpc_options_from_files
from quad_mpc_ros.core.model.params import QuadParams
from quad_mpc_ros.core.control.weights import PAPER_LEARNED
from quad_mpc_ros.resources import config_path
from quad_mpc_ros.nodes import conversions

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
    log = open(tmp_path / "bringup.log", "w+")  # noqa: SIM115 (the child's output; closed at the end)
    # 15 s of bring-up: the plant holds step 0 until the MPC answers, and under load the MPC's
    # start (imports, the QP set-up) took 6 s once, leaving no flight to judge
    proc = _start(ros, ["bringup", "--duration", "15", "--namespace", "uav1"], log)
    try:
        node = ros.node("probe")
        odom = Collector(node, Odometry, "/uav1/odom")
        odom.wait(ros, lambda c: len(c.messages) >= 20, 60, "odometry on /uav1/odom",
                  lambda: (tmp_path / "bringup.log").read_text())
        # the MPC answers in the namespace: the vehicle moves toward the target (origin)
        states = [conversions.odometry_to_state(m) for m in odom.messages]
        dist = [float(np.linalg.norm(x[0:3])) for x in states]
        # lockstep: step k is stamped k*dt; the offline episode over the same steps gives the
        # distance the vehicle must close (at least half of it, the rest is slack for held steps)
        dt_ns = QuadParams().dt * 1e9
        steps = [round(conversions.stamp_to_ns(m.header.stamp) / dt_ns) for m in odom.messages]
        offline = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r, steps=steps[-1])
        offline_dist = np.linalg.norm(offline.states[:, 0:3], axis=1)
        closed = float(offline_dist[steps[0]] - offline_dist[steps[-1]])
        assert closed > 0.0, (steps[0], steps[-1])
        assert dist[-1] <= dist[0] + 1e-9 and dist[-1] < dist[0] - 0.5 * closed, (dist[0], dist[-1], closed)
        print(f"bringup: steps {steps[0]}..{steps[-1]}, closed {dist[0] - dist[-1]:.3f} m "
              f"(offline {closed:.3f} m)")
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
    log = open(tmp_path / "bringup.log", "w+")  # noqa: SIM115 (the child's output; closed at the end)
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
    offline = run_episode(PAPER_LEARNED.q, PAPER_LEARNED.r,
                          options=mpc_options_from_files([config_path("mpc.yaml")]))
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


def _sigint_and_wait(proc, timeout=60):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


@pytest.mark.ros
def test_two_namespaced_lockstep_bringups_keep_their_own_time(ros, tmp_path):
    # a regression: two lockstep vehicles in one domain both published /clock (1,264 backward jumps)
    from geometry_msgs.msg import PoseStamped

    from quad_mpc_ros.core.control.weights import WeightSet, save_weights

    goals = {"uav1": (1.0, -1.0, 2.0), "uav2": (-2.0, 1.5, 1.0)}
    # uav2's MPC takes a learned_weights.yaml as saved by the tuner (/**/mpc_guidance key)
    mine = WeightSet("mine", PAPER_LEARNED.q * 2.0, PAPER_LEARNED.r)
    weights = save_weights(mine, tmp_path / "learned_weights.yaml")
    procs, logs = {}, {}
    for ns in goals:
        logs[ns] = open(tmp_path / f"{ns}.log", "w+")  # noqa: SIM115 (closed at the end)
        extra = ["--mpc-params", str(weights)] if ns == "uav2" else []
        procs[ns] = _start(ros, ["bringup", "--namespace", ns] + extra, logs[ns])
    def text() -> str:
        return "\n".join(f"--- {ns}\n" + (tmp_path / f"{ns}.log").read_text() for ns in goals)

    try:
        node = ros.node("fleet_probe")
        odom = {ns: Collector(node, Odometry, f"/{ns}/odom") for ns in goals}
        pubs = {ns: node.create_publisher(PoseStamped, f"/{ns}/setpoint", 10) for ns in goals}

        def publish_goals():
            for ns, (x, y, z) in goals.items():
                msg = PoseStamped()
                msg.header.frame_id = "world"
                msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
                msg.pose.orientation.w = 1.0
                pubs[ns].publish(msg)

        node.create_timer(0.1, publish_goals)

        def reached(ns):
            c = odom[ns]
            if len(c.messages) < 20:
                return False
            p = c.messages[-1].pose.pose.position
            return float(np.linalg.norm(np.subtract((p.x, p.y, p.z), goals[ns]))) < 0.05

        ros.spin_until(lambda: all(reached(ns) for ns in goals), 120, "both vehicles at their goals", text)
        # each vehicle's time is its own and monotonic (equal stamps: a lockstep retry)
        for ns in goals:
            stamps = [conversions.stamp_to_ns(m.header.stamp) for m in odom[ns].messages]
            back = sum(1 for a, b in zip(stamps, stamps[1:], strict=False) if b < a)
            assert back == 0, f"{ns}: {back} backward jumps in its odometry stamps"
        # ... because each runs on its own clock topic: nothing on the global /clock
        assert node.count_publishers("/clock") == 0
        for ns in goals:
            assert node.count_publishers(f"/{ns}/clock") == 1
            subs = node.get_subscriptions_info_by_topic(f"/{ns}/clock")
            assert any(i.node_name == "mpc_guidance" and i.node_namespace == f"/{ns}" for i in subs)
        from ros_node_helpers import get_parameters

        got = get_parameters(ros, node, "/uav2/mpc_guidance", ["q_weights"])
        assert list(got["q_weights"]) == mine.q.tolist()
    finally:
        codes = {ns: _sigint_and_wait(p) for ns, p in procs.items()}
        for f in logs.values():
            f.close()
    assert codes == {"uav1": 0, "uav2": 0}, text()
    for ns in goals:
        assert f"started plant, mpc in namespace /{ns}" in (tmp_path / f"{ns}.log").read_text()


def _history(path):
    import csv

    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.ros
def test_tuner_sigkill_then_resume_through_bringup_equals_an_uninterrupted_run(ros, tmp_path):
    import re

    from ros_helpers import wait_for

    from quad_mpc_ros.core.tuning.loop import EpisodeEvaluator, run_tuning

    iterations, steps, seed = 8, 10, 3
    params = tmp_path / "tuner.yaml"
    params.write_text(yaml.safe_dump({"/**/fala_tuner": {"ros__parameters": {
        "max_iterations": iterations, "episode_steps": steps, "seed": seed}}}))
    out = tmp_path / "tune"
    base = ["bringup", "--tune", "--tuner-params", str(params), "--tune-out", str(out)]
    log_path = tmp_path / "first.log"
    with open(log_path, "w+") as log:
        proc = _start(ros, base, log)
        try:
            wait_for(lambda: re.search(r"tuner (\d+)\)", log_path.read_text()), 60, "tuner pid",
                     on_timeout=log_path.read_text)
            pid = int(re.search(r"tuner (\d+)\)", log_path.read_text()).group(1))
            def checkpointed():
                f = out / "checkpoint.json"  # replaced atomically: never read half-written
                return f.is_file() and json.loads(f.read_text())["iteration"] >= 2

            wait_for(checkpointed, 90, "two checkpointed iterations", on_timeout=log_path.read_text)
            os.kill(pid, signal.SIGKILL)
            assert proc.wait(timeout=60) == 1
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    text = log_path.read_text()
    assert "tuner killed by SIGKILL" in text, text
    assert not (out / "summary.json").exists(), "the run finished before the kill: test invalid"
    done = json.loads((out / "checkpoint.json").read_text())["iteration"]
    assert 2 <= done < iterations
    assert (f"the tuner died (killed by SIGKILL); its checkpoint in {out} holds {done} finished "
            f"iterations; continue the run with: quad-mpc bringup --tune --tune-out {out} --resume") in text
    assert "exit codes: tuner -9, plant 0, mpc 0" in text or "plant 0, mpc 0, tuner -9" in text, text

    res = ros.run(QUAD_MPC + base + ["--resume"], timeout=180)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "tuner finished" in res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["iterations"] == iterations
    # the uninterrupted run: offline, same seed and settings (the ROS loop equals it, see
    # test_tuner_node), i.e. what `quad-mpc tune` writes
    off = tmp_path / "offline"
    run_tuning(off, EpisodeEvaluator(steps=steps), seed=seed, max_iterations=iterations,
               metadata=summary["metadata"])
    resumed, offline = _history(out / "history.csv"), _history(off / "history.csv")
    assert len(resumed) == len(offline) == iterations
    for a, b in zip(resumed, offline, strict=True):
        assert a["iteration"] == b["iteration"]
        assert float(a["cost"]) == pytest.approx(float(b["cost"]), rel=1e-6)
        assert {k: v for k, v in a.items() if k.startswith(("q_", "r_"))} == \
            {k: v for k, v in b.items() if k.startswith(("q_", "r_"))}
    p_ros = np.loadtxt(out / "probabilities.csv", delimiter=",", skiprows=1)
    p_off = np.loadtxt(off / "probabilities.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(p_ros, p_off, rtol=0, atol=1e-9)
    for fig in ("fig2_probabilities.png", "cost_per_iteration.png"):
        assert (out / fig).stat().st_size > 1000


def test_plan_namespaced_vehicle_gets_its_clock_and_own_tune_folder(tmp_path):
    from quad_mpc_ros.suite_plan import (
        BringupOptions,
        default_tune_out,
        plan_suite,
        tuner_out_dir,
    )

    plan = plan_suite(BringupOptions(namespace="/uav1/", tune=True, resume=True))
    assert [n.node for n in plan] == ["plant", "mpc", "tuner"]
    for n in plan:
        argv = n.argv()
        i = argv.index("--ros-args")
        assert argv[i + 1:i + 5] == ["-r", "__ns:=/uav1", "-r", "/clock:=/uav1/clock"]
    tuner = plan[-1]
    assert tuner.overrides["resume"] is True and "out_dir" not in tuner.overrides
    assert tuner_out_dir(plan) == default_tune_out("uav1") == str(Path("runs/tune_ros/uav1"))
    assert default_tune_out("") == "runs/tune_ros"
    assert default_tune_out("/a/b") == str(Path("runs/tune_ros/a/b"))
    root = plan_suite(BringupOptions(tune=True, tune_out=str(tmp_path)))
    assert all("/clock:=" not in " ".join(n.argv()) for n in root)
    assert tuner_out_dir(root) == str(tmp_path)


def test_plan_fleet_of_vehicles_each_on_its_own_clock():
    from quad_mpc_ros.suite_plan import BringupOptions, plan_suite

    plan = plan_suite(BringupOptions(namespace="fleet", tune=True, vehicles=2))
    assert [n.label for n in plan] == ["uav1/plant", "uav1/mpc", "uav2/plant", "uav2/mpc", "tuner"]
    for n in plan[:4]:
        assert n.namespace == f"fleet/{n.vehicle}"
        assert n.remaps == (("/clock", f"/fleet/{n.vehicle}/clock"),)
    tuner = plan[-1]
    assert tuner.namespace == "fleet" and tuner.overrides["vehicles"] == ["uav1", "uav2"]
    assert tuner.overrides["use_sim_time"] is False
    assert plan[0].overrides["min_subscribers"] == 2  # its MPC and the tuner
    with pytest.raises(ValueError, match="vehicles"):
        plan_suite(BringupOptions(vehicles=0))


@pytest.mark.ros
def test_bringup_tune_with_two_vehicles_equals_offline_batch_two(ros, tmp_path):
    from quad_mpc_ros.core.tuning.loop import EpisodeEvaluator, run_tuning

    iterations, steps, seed = 6, 10, 5
    params = tmp_path / "tuner.yaml"
    params.write_text(yaml.safe_dump({"/**/fala_tuner": {"ros__parameters": {
        "max_iterations": iterations, "episode_steps": steps, "seed": seed}}}))
    out = tmp_path / "fleet"
    res = ros.run(QUAD_MPC + ["bringup", "--tune", "--vehicles", "2", "--tuner-params", str(params),
                              "--tune-out", str(out)], timeout=180)
    text = res.stdout + res.stderr
    assert res.returncode == 0, text
    assert "started uav1/plant, uav1/mpc, uav2/plant, uav2/mpc, tuner" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["batch"] == 2 and summary["iterations"] == iterations
    off = tmp_path / "offline"
    run_tuning(off, EpisodeEvaluator(steps=steps), seed=seed, max_iterations=iterations, batch=2,
               metadata=summary["metadata"])
    ros_rows, off_rows = _history(out / "history.csv"), _history(off / "history.csv")
    assert len(ros_rows) == len(off_rows) == iterations
    for a, b in zip(ros_rows, off_rows, strict=True):
        assert float(a["cost"]) == pytest.approx(float(b["cost"]), rel=1e-6)
        assert {k: v for k, v in a.items() if k.startswith(("q_", "r_"))} == \
            {k: v for k, v in b.items() if k.startswith(("q_", "r_"))}
    # both vehicles flew episodes of the batches
    import re

    assert "batch 2" in text and "/uav1/reset" in text and "/uav2/reset" in text
    per = re.search(r"episodes per vehicle: uav1 (\d+), uav2 (\d+)", text)
    assert per and int(per.group(1)) >= 1 and int(per.group(2)) >= 1, text


def test_plan_tuning_plant_flies_only_the_episodes_the_tuner_resets():
    """An autostarted plant's own first episode would be counted as the tuner's first one
    (test_lockstep_episode): under --tune the plant waits for the tuner's first reset."""
    from quad_mpc_ros.suite_plan import BringupOptions, plan_suite

    for opts in (BringupOptions(tune=True), BringupOptions(tune=True, vehicles=2)):
        plants = [n for n in plan_suite(opts) if n.node == "plant"]
        assert plants and all(n.overrides["autostart"] is False for n in plants)
    plant = next(n for n in plan_suite(BringupOptions()) if n.node == "plant")
    assert "autostart" not in plant.overrides  # flying without a tuner: config/plant.yaml's
