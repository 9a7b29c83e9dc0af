# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""tuner_node against a user's own plant driver (an in-process stand-in): the episode protocol.

The driver offers ``reset`` and publishes odometry with the QoS and the stamps a test chooses;
a stand-in MPC node accepts the tuner's parameters. The tuner must match a best-effort
(sensor-data) publisher, and a failed attempt must name the cause it saw.
"""
from __future__ import annotations

import csv

import pytest
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data
from std_srvs.srv import Trigger

from quad_mpc_ros.nodes import qos
from quad_mpc_ros.nodes.conversions import ns_to_stamp

pytestmark = pytest.mark.ros

STEPS = 10
DT_NS = 100_000_000


class Driver:
    """A plant driver: on ``reset``, publishes one odometry message per stamp of ``stamps`` (ns)."""

    def __init__(self, env, profile, stamps):
        self.node = env.node("user_driver")
        self.pub = self.node.create_publisher(Odometry, "odom", profile)
        self.node.create_service(Trigger, "reset", self._on_reset)
        self.stamps, self.queue, self.resets = list(stamps), [], 0
        self.node.create_timer(0.01, self._tick)

    def _on_reset(self, request, response):
        self.resets += 1
        self.queue = list(self.stamps)
        response.success, response.message = True, "reset"
        return response

    def _tick(self):
        if self.queue:
            msg = Odometry()
            msg.header.stamp = ns_to_stamp(self.queue.pop(0))
            msg.header.frame_id = "world"
            msg.pose.pose.position.x, msg.pose.pose.position.z = -1.0, 1.0
            msg.pose.pose.orientation.w = 1.0
            self.pub.publish(msg)


def _mpc_stand_in(env):
    from rclpy.parameter import Parameter

    node = env.node("mpc_guidance", allow_undeclared_parameters=True)
    node.declare_parameter("q_weights", [1.0] * 12)
    node.declare_parameter("r_weights", [1.0] * 4)
    node.declare_parameter("target", Parameter.Type.DOUBLE_ARRAY)
    return node


def _run_tuner(env, tmp_path, **params):
    base = {"out_dir": str(tmp_path / "run"), "episode_steps": STEPS, "max_iterations": 1, "plots": False,
            "shutdown_on_finish": True, "service_timeout": 5.0, "episode_timeout": 4.0, "max_attempts": 1}
    base.update(params)
    tuner = env.start_node("tuner_node", params=base)
    env.spin_until(lambda: not tuner.running(), 90, "the tuner to end", tuner.output)
    return tuner.wait(5), tuner.output()


def test_best_effort_odometry_with_stamps_0_to_n_is_an_episode(ros, tmp_path):
    _mpc_stand_in(ros)
    driver = Driver(ros, qos_profile_sensor_data, [k * DT_NS for k in range(STEPS + 1)])
    code, text = _run_tuner(ros, tmp_path)
    assert code == 0, text
    with open(tmp_path / "run" / "history.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    # the driver's state (-1, 0, 1) m, target the origin: e^2 = 2 m^2 for each of the Nt steps
    assert len(rows) == 1 and float(rows[0]["cost"]) == pytest.approx(2.0 * STEPS)
    assert driver.resets >= 1


@pytest.mark.parametrize("stamps, cause", [
    ([], "no odometry at all"),
    ([(50 + k) * DT_NS for k in range(STEPS + 1)], "none stamped 0"),
    ([k * DT_NS for k in range(STEPS)],
     f"too few states: {STEPS} received, an episode has {STEPS + 1} states"),
])
def test_a_failed_episode_names_the_cause(ros, tmp_path, stamps, cause):
    _mpc_stand_in(ros)
    Driver(ros, qos.CONTROL_QOS, stamps)
    code, text = _run_tuner(ros, tmp_path)
    assert code == 1, text
    assert cause in text, text


def _history(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_stop_then_start_continues_to_the_uninterrupted_history(ros, tmp_path):
    from quad_mpc_ros.core.tuning.loop import EpisodeEvaluator, run_tuning
    from ros_node_helpers import call

    steps, iterations = 15, 4
    ros.start_node("plant_node", params={"max_steps": steps, "autostart": False, "min_subscribers": 2})
    ros.start_node("mpc_node", params={"use_sim_time": True, "offset_free": False})
    out = tmp_path / "paused"
    tuner = ros.start_node("tuner_node", params={
        "use_sim_time": True, "out_dir": str(out), "episode_steps": steps, "max_iterations": iterations,
        "plots": False, "autostart": False, "seed": 3, "service_timeout": 10.0, "episode_timeout": 30.0})
    node = ros.node("pause_probe")
    tuner.wait_output("FALA tuner:", timeout=90)
    start, stop = node.create_client(Trigger, "fala/start"), node.create_client(Trigger, "fala/stop")
    assert call(ros, start, Trigger.Request()).success
    ros.spin_until(lambda: (out / "history.csv").exists() and len(_history(out / "history.csv")) >= 1, 90,
                   "a first iteration", tuner.output)
    assert call(ros, stop, Trigger.Request()).success  # pause after the current episode
    ros.spin_until(lambda: "stopped after" in tuner.output(), 60, "the pause", tuner.output)
    paused_at = len(_history(out / "history.csv"))
    assert 1 <= paused_at < iterations
    # fala/start continues from the checkpoint once the paused run has written its files
    ros.spin_until(lambda: call(ros, start, Trigger.Request()).success, 60, "fala/start to continue",
                   tuner.output)
    ros.spin_until(lambda: tuner.output().count("tuning finished") >= 2,
                   120, "the end", tuner.output)
    ref = tmp_path / "offline"
    run_tuning(ref, EpisodeEvaluator(steps=steps), seed=3, max_iterations=iterations,
               metadata={"evaluator": "ros", "steps": steps, "target": [0.0, 0.0, 0.0]})
    got, want = _history(out / "history.csv"), _history(ref / "history.csv")
    assert len(got) == iterations
    assert [float(g["cost"]) for g in got] == pytest.approx([float(w["cost"]) for w in want])
    weights = [k for k in want[0] if k.startswith(("q_", "r_"))]
    assert [[g[k] for k in weights] for g in got] == [[w[k] for k in weights] for w in want]


def test_fly_back_on_a_realtime_plant_never_calls_reset(ros, tmp_path):
    steps = 15
    plant = ros.start_node("plant_node", params={"mode": "realtime"})
    ros.start_node("mpc_node", params={"use_sim_time": False, "offset_free": False})
    code, text = _run_tuner(ros, tmp_path, episode_reset="fly_back", episode_steps=steps, max_iterations=2,
                            episode_timeout=60.0, settle_time=0.5, use_sim_time=False)
    assert code == 0, text
    rows = _history(tmp_path / "run" / "history.csv")
    assert len(rows) == 2 and all(float(r["cost"]) > 0 for r in rows)
    assert "episode reset fly_back" in text
    assert "reset:" not in plant.output()  # the plant's reset service was never called


def test_fly_back_breach_is_aborted_and_recovered_before_the_next_episode(ros, tmp_path):
    # a 1 m/s envelope: the 9 m flight to the target breaches it (predicted), every time
    ros.start_node("plant_node", params={"mode": "realtime"})
    ros.start_node("mpc_node", params={"use_sim_time": False, "offset_free": False})
    code, text = _run_tuner(ros, tmp_path, episode_reset="fly_back", episode_steps=15, max_iterations=1,
                            episode_timeout=60.0, settle_time=0.3, use_sim_time=False, max_speed=1.0)
    assert code == 0, text
    rows = _history(tmp_path / "run" / "history.csv")
    assert len(rows) == 1 and float(rows[0]["cost"]) == 15 * 50.0 ** 2  # the divergence cost
    assert "episode aborted (predicted in" in text and "speed" in text
    # each abort is logged with its worst excess once the vehicle has settled at the start again,
    # before the next episode (the learned set's, flown at the end) starts
    done = [line for line in text.splitlines() if "fly_back episode" in line and "until recovered" in line]
    assert done, text
    assert all(float(line.split("worst excess ")[1].split()[0]) >= 0.0 for line in done)
    assert "did not bring the vehicle back" not in text


class RunawayDriver:
    """A vehicle that holds still at the start until the tuner sends it towards the target (a
    setpoint at the origin), then flies off at 5 m/s forever: no safe weights bring it back."""

    def __init__(self, env, start=(-5.0, -4.5, -6.5)):
        from geometry_msgs.msg import PoseStamped

        self.node = env.node("user_driver")
        self.pub = self.node.create_publisher(Odometry, "odom", qos_profile_sensor_data)
        self.node.create_subscription(PoseStamped, "setpoint", self._on_setpoint, 10)
        self.start, self.away, self.k = start, False, 0
        self.node.create_timer(0.02, self._tick)

    def _on_setpoint(self, msg):
        self.away = self.away or msg.pose.position.x == 0.0

    def _tick(self):
        self.k += 1
        msg = Odometry()
        msg.header.stamp = ns_to_stamp(self.k * DT_NS // 5)
        msg.header.frame_id = "world"
        p = msg.pose.pose.position
        p.x, p.y, p.z = self.start
        msg.pose.pose.orientation.w = 1.0
        msg.twist.twist.linear.x = 5.0 if self.away else 0.0
        self.pub.publish(msg)


def test_a_vehicle_not_recovered_after_an_abort_ends_the_run(ros, tmp_path):
    _mpc_stand_in(ros)
    RunawayDriver(ros)
    code, text = _run_tuner(ros, tmp_path, episode_reset="fly_back", max_attempts=3, settle_time=0.1,
                            max_speed=1.0, use_sim_time=False)
    assert code == 1, text
    assert "speed 5.000 m/s > 1.0" in text and "did not bring the vehicle back" in text, text
    assert "attempt 2/3" not in text  # not retried: nothing more is flown from an unknown state


def test_bringup_tune_realtime_fly_back_short_run(ros, tmp_path):
    import json
    import sys

    import yaml

    from quad_mpc_ros.suite_plan import BringupOptions, plan_suite

    opts = BringupOptions(tune=True, mode="realtime", episode_reset="fly_back")
    plan = {n.node: n for n in plan_suite(opts)}
    assert plan["tuner"].overrides["episode_reset"] == "fly_back"
    assert "max_steps" not in plan["plant"].overrides and "autostart" not in plan["plant"].overrides
    params = tmp_path / "tuner.yaml"
    params.write_text(yaml.safe_dump({"/**/fala_tuner": {"ros__parameters": {
        "max_iterations": 2, "episode_steps": 10, "settle_time": 0.5, "plots": False}}}))
    out = tmp_path / "tune"
    res = ros.run([sys.executable, "-m", "quad_mpc_ros.cli", "bringup", "--tune", "--mode", "realtime",
                   "--episode-reset", "fly_back", "--tuner-params", str(params), "--tune-out", str(out)],
                  timeout=240)
    text = res.stdout + res.stderr
    assert res.returncode == 0, text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["iterations"] == 2


def test_bringup_episode_reset_needs_tune():
    from quad_mpc_ros.core.errors import ConfigError
    from quad_mpc_ros.suite_plan import BringupOptions, plan_suite

    with pytest.raises(ConfigError, match="--tune"):
        plan_suite(BringupOptions(episode_reset="fly_back"))
    with pytest.raises(ConfigError, match="fly_back"):
        plan_suite(BringupOptions(tune=True, mode="realtime"))


@pytest.mark.parametrize("stamps, problem", [
    ([k * DT_NS for k in range(STEPS + 1)], None),
    ([k * DT_NS for k in range(STEPS)], f"too few states: {STEPS} received"),
    ([(3 + k) * DT_NS for k in range(STEPS + 1)], "not 0"),
])
def test_check_plant_reports_violations_in_plain_words(ros, tmp_path, stamps, problem):
    from quad_mpc_ros.nodes.plant_check import check_plant

    Driver(ros, qos_profile_sensor_data, stamps)
    report = check_plant(ros.node("checker"), ros.spin_for, "", STEPS, timeout=10.0)
    assert any("best effort" in n for n in report.notes), report.notes
    if problem is None:
        assert report.ok, report.problems
    else:
        assert any(problem in p for p in report.problems), report.problems


def test_check_plant_without_reset_service(ros):
    from quad_mpc_ros.nodes.plant_check import check_plant

    node = ros.node("odom_only")
    node.create_publisher(Odometry, "odom", qos.CONTROL_QOS)
    report = check_plant(ros.node("checker"), ros.spin_for, "", STEPS, timeout=3.0)
    assert any("no /reset service" in p and "fly_back" in p for p in report.problems), report.problems
