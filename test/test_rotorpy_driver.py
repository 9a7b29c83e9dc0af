# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""tools/rotorpy_driver.py end to end: mpc_node flies a RotorPy Hummingbird over ROS.

The driver stands where a vehicle driver stands (best-effort ``odom``, ``cmd/wrench``, ``reset``)
in lockstep; mpc_node gets the vehicle's model from its vehicle file (config/vehicles/) as parameters
and only its public interface is used: it holds the start, flies a 1 m ``setpoint`` step, and
after ``reset`` the driver is back at step 0 at the start. In realtime mode the driver applies
the latest valid wrench (hover without one) and rejects a non-finite one; with ``odom_rate`` it
streams at that rate on a jittered schedule while mpc_node holds and steps the vehicle. The pure
parts (the sample clock, RotorPy over a measured interval, the constant external force) are
checked without ROS. Skipped without RotorPy.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from quad_mpc_ros import names
from quad_mpc_ros.core.model.vehicle import resolve_vehicle
from quad_mpc_ros.sim import rotorpy_plant as rp
from ros_helpers import NodeProcess, RosTestEnv, _param_literal

REPO = Path(__file__).resolve().parent.parent
DRIVER = REPO / "tools" / "rotorpy_driver.py"
NS = "/rp1"
START = (0.0, 0.0, 1.0)
GOAL = (1.0, 0.0, 1.0)


def test_rotorpy_advances_a_measured_interval_and_feels_a_constant_external_force():
    pytest.importorskip("rotorpy.vehicles.multirotor", reason="RotorPy (optional) is not installed")
    params = rp.vehicle_params("hummingbird")
    hover = float(params["mass"]) * rp.ROTORPY_G
    force = np.array([0.3, -0.2, 0.0])
    plant = rp.RotorPyPlant(params, 0.01, aero=False, external_force=force)
    plant.reset(START)
    for h in (0.013, 0.004, 0.0, 0.0271, 0.02):  # measured intervals: round(h / sim_dt) steps
        plant.advance(hover, np.zeros(3), h)
    t = 0.013 + 0.004 + 0.0271 + 0.02
    assert plant.t == pytest.approx(t)
    # level, hover thrust: only the external force accelerates it, x = x0 + F t^2 / (2 m)
    np.testing.assert_allclose(plant.position(), np.array(START) + force * t * t / (2 * params["mass"]),
                               atol=1e-9)
    twin = rp.RotorPyPlant(params, 0.01, aero=False, external_force=force)
    twin.reset(START)
    for _ in range(3):  # a multiple of sim_dt: exactly the fixed steps
        twin.step_ctbm(hover, np.zeros(3))
    plant.reset(START)
    plant.advance(hover, np.zeros(3), 0.03)
    np.testing.assert_array_equal(plant.position(), twin.position())
    with pytest.raises(ValueError):
        plant.advance(hover, np.zeros(3), -0.01)


def test_a_cheaper_integrator_flies_rotorpys_default_to_a_micrometre():
    """``integrator`` RK23 (half the equations-of-motion calls of RotorPy's RK45) is passed to
    RotorPy and flies the same second of varying commands, with its drag and motor lag, within
    1 µm and 10 µm/s of RotorPy's own integrator; an unknown method is a ConfigError naming the choices."""
    pytest.importorskip("rotorpy.vehicles.multirotor", reason="RotorPy (optional) is not installed")
    params = rp.vehicle_params("hummingbird")
    hover = float(params["mass"]) * rp.ROTORPY_G
    assert rp.integrator_options(rp.INTEGRATORS[0]) is None  # RotorPy's own settings
    flights = []
    for method in ("RK45", "RK23"):
        plant = rp.RotorPyPlant(params, 0.004, integrator_kwargs=rp.integrator_options(method))
        assert plant.vehicle.integrator_kwargs["method"] == method
        plant.reset(START)
        for k in range(250):
            t = 0.004 * k
            plant.step_ctbm(hover * (1.0 + 0.05 * math.sin(3.0 * t)),
                            np.array([2e-4 * math.sin(5.0 * t), 1e-4 * math.cos(2.0 * t), 0.0]))
        flights.append(np.concatenate([plant.state["x"], plant.state["v"], plant.state["q"]]))
    assert np.linalg.norm(flights[0][:3] - np.array(START)) > 0.05  # it did move
    np.testing.assert_allclose(flights[1][:3], flights[0][:3], rtol=0.0, atol=1e-6)
    np.testing.assert_allclose(flights[1][3:], flights[0][3:], rtol=0.0, atol=1e-5)
    with pytest.raises(ValueError, match="RK23"):
        rp.integrator_options("euler")


def test_driver_rejects_an_odometry_schedule_in_lockstep_and_an_unknown_integrator(ros):
    """The schedule's checks are plant_node's: odom_rate in lockstep ends the driver (exit 1),
    as does an integrator RotorPy's plant does not offer."""
    pytest.importorskip("rotorpy.vehicles.multirotor", reason="RotorPy (optional) is not installed")
    driver = _start_driver(ros, {"mode": "lockstep", "odom_rate": 50.0})
    bad = _start_driver(ros, {"integrator": "euler"}, "bad_integrator.log")
    assert driver.wait(timeout=60) == 1
    assert "applies to realtime mode only" in driver.output()
    assert bad.wait(timeout=60) == 1
    assert "integrator must be one of" in bad.output()


def _start_driver(ros: RosTestEnv, params: dict, log: str = "rotorpy_driver.log") -> NodeProcess:
    argv = [sys.executable, str(DRIVER), "--ros-args", "-r", f"__ns:={NS}"]
    for key, value in params.items():
        argv += ["-p", f"{key}:={_param_literal(value)}"]
    proc = NodeProcess(argv, ros.env, ros.workdir / log, ros.workdir,
                       pass_fds=ros.inherited_fds())
    ros.processes.append(proc)  # stopped at teardown
    return proc


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def test_mpc_node_holds_and_steps_a_rotorpy_hummingbird(ros, tmp_path):
    pytest.importorskip("rotorpy.vehicles.multirotor", reason="RotorPy (optional) is not installed")
    qp = resolve_vehicle("hummingbird").params()  # the project's vehicle file, dt 0.1 s
    driver = _start_driver(ros, {"vehicle": "hummingbird", "initial_position": list(START),
                                 "min_subscribers": 2})  # mpc_node and this test: no step missed
    mpc = ros.start_node("mpc_node", params={**rp.mpc_node_parameters(qp), "use_sim_time": True,
                                             "offset_free": True},
                         ros_args=["-r", f"__ns:={NS}", *names.clock_remap(NS)])
    logs = lambda: f"--- driver\n{driver.output()}\n--- mpc_node\n{mpc.output()}"  # noqa: E731
    node = ros.node("probe")
    odom: dict[int, np.ndarray] = {}  # stamp (ns) -> position, the latest of each stamp
    arrivals: list[int] = []  # stamps in arrival order

    def on_odom(m: Odometry) -> None:
        p = m.pose.pose.position
        odom[_stamp_ns(m)] = np.array([p.x, p.y, p.z])
        arrivals.append(_stamp_ns(m))

    node.create_subscription(Odometry, f"{NS}/odom", on_odom,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    setpoint = node.create_publisher(PoseStamped, f"{NS}/setpoint", 10)
    reset = node.create_client(Trigger, f"{NS}/reset")
    ros.spin_until(lambda: setpoint.get_subscription_count() >= 1 and reset.service_is_ready(), 30,
                   "mpc_node and driver up", logs)

    def reached(seconds: float):
        return lambda: odom and max(odom) >= round(seconds * 1e9)

    ros.spin_until(reached(2.0), 60, "2 s of lockstep hover", logs)
    hover = np.array([odom[k] for k in sorted(odom)])
    assert np.max(np.linalg.norm(hover - START, axis=1)) < 1e-3  # held the start (safe start)
    msg = PoseStamped()
    msg.header.frame_id = "world"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = GOAL
    setpoint.publish(msg)  # zero quaternion: keep the current yaw
    ros.spin_until(reached(10.0), 120, "8 s of lockstep flight after the setpoint", logs)
    final = odom[max(odom)]
    assert np.linalg.norm(final - GOAL) < 0.05, logs()
    assert "rejected" not in driver.output() and math.isfinite(float(final.sum()))

    # reset: back at the start, sim time 0, and the loop runs on (mpc_node sees a new episode);
    # the new episode's steps may arrive before the service's answer
    before = len(arrivals)
    done = reset.call_async(Trigger.Request())
    ros.spin_until(done.done, 15, "reset answered", logs)
    assert done.result().success
    ros.spin_until(lambda: {0, 100_000_000, 200_000_000} <= set(arrivals[before:]), 30,
                   "steps 0..2 after the reset", logs)
    assert np.linalg.norm(odom[0] - START) < 1e-9
    assert driver.stop() == 0 and mpc.stop() == 0, logs()


def test_realtime_driver_applies_the_latest_wrench_and_rejects_a_non_finite_one(ros, tmp_path):
    """Realtime: odometry every dt on the node clock; with no command the rotors carry the
    weight (hover fallback: it stays), a NaN wrench is rejected, a stronger thrust lifts it."""
    pytest.importorskip("rotorpy.vehicles.multirotor", reason="RotorPy (optional) is not installed")
    driver = _start_driver(ros, {"vehicle": "hummingbird", "mode": "realtime", "dt": 0.05,
                                 "initial_position": list(START), "command_timeout": 5.0})
    node = ros.node("probe")
    odom: list[tuple[int, np.ndarray]] = []
    node.create_subscription(Odometry, f"{NS}/odom", lambda m: odom.append(
        (_stamp_ns(m), np.array([m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]))),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    wrench = node.create_publisher(WrenchStamped, f"{NS}/cmd/wrench", 10)
    ros.spin_until(lambda: len(odom) >= 10 and wrench.get_subscription_count() >= 1, 30,
                   "realtime odometry", driver.output)
    stamps = np.array([s for s, _ in odom])
    assert np.all(np.diff(stamps) > 0) and np.median(np.diff(stamps)) > 0.02e9  # wall-clock stamps
    assert max(np.linalg.norm(p - START) for _, p in odom) < 1e-6  # hover fallback: no drift
    bad = WrenchStamped()
    bad.wrench.force.z = math.nan
    wrench.publish(bad)
    driver.wait_output("rejected a non-finite wrench", timeout=15)
    up = WrenchStamped()
    up.wrench.force.z = 1.2 * 0.5 * rp.ROTORPY_G  # 20 % above the weight: it climbs
    wrench.publish(up)
    ros.spin_until(lambda: odom[-1][1][2] > START[2] + 0.05, 30, "a climb", driver.output)
    assert driver.stop() == 0


# slow (make test-slow): a wall-clock flight of RotorPy, whose step costs 2-6 ms per 10 ms here;
# a stall of a loaded machine mid-step can flip the Hummingbird (docs/results.md), a property of
# the machine's load, not of the code: not for the default suite's three CI runs
@pytest.mark.slow
def test_realtime_driver_streams_jittered_odometry_at_odom_rate_and_mpc_node_steps_it(ros, tmp_path):
    """Realtime at odom_rate 50 with ±50 % jitter: the stamps (node clock) come at about 50 Hz
    with irregular intervals; mpc_node (offset-free, wall clock) holds the start and flies a
    0.5 m setpoint step there (a short step: the Hummingbird flips after ~0.1 s of command
    latency mid-step, which a stall of this shared machine can cause; docs/results.md)."""
    pytest.importorskip("rotorpy.vehicles.multirotor", reason="RotorPy (optional) is not installed")
    qp = resolve_vehicle("hummingbird").params()
    # sim_dt 0.02: one RotorPy step per sample (two at 0.01), as light as the driver gets on a
    # loaded machine
    driver = _start_driver(ros, {"vehicle": "hummingbird", "mode": "realtime", "sim_dt": 0.02,
                                 "initial_position": list(START), "odom_rate": 50.0,
                                 "odom_jitter": 0.5, "odom_seed": 3})
    mpc = ros.start_node("mpc_node", params={**rp.mpc_node_parameters(qp), "use_sim_time": False,
                                             "offset_free": True, "publish_path": False,
                                             "publish_markers": False},
                         ros_args=["-r", f"__ns:={NS}"])
    logs = lambda: f"--- driver\n{driver.output()}\n--- mpc_node\n{mpc.output()}"  # noqa: E731
    node = ros.node("probe")
    odom: list[tuple[int, np.ndarray]] = []
    commands: list[int] = []
    node.create_subscription(Odometry, f"{NS}/odom", lambda m: odom.append(
        (_stamp_ns(m), np.array([m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]))),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(WrenchStamped, f"{NS}/cmd/wrench", lambda m: commands.append(_stamp_ns(m)), 100)
    setpoint = node.create_publisher(PoseStamped, f"{NS}/setpoint", 10)
    ros.spin_until(lambda: len(commands) >= 25 and setpoint.get_subscription_count() >= 1, 60,
                   "mpc_node answering the driver", logs)
    first = len(odom)
    ros.spin_until(lambda: len(odom) - first >= 100, 30, "100 samples", logs)
    stamps = np.array([s for s, _ in odom[first:]])
    h = np.diff(stamps) * 1e-9
    assert np.all(h > 0)
    # on the 50 Hz schedule: the typical interval is 1/50 s (the median of U(10, 30) ms is
    # 20 ms); stalls of a loaded machine lengthen single intervals, so the mean is only bounded
    assert 0.014 < np.median(h) < 0.03 and 20.0 < len(h) / h.sum() < 55.0, h
    assert np.percentile(h, 10) < 0.016 and np.percentile(h, 90) > 0.024, h  # jittered, not 20 ms ticks
    assert max(np.linalg.norm(p - START) for _, p in odom) < 0.02, logs()  # held the start
    msg = PoseStamped()
    msg.header.frame_id = "world"
    goal = np.array(START) + [0.5, 0.0, 0.0]
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = goal.tolist()
    setpoint.publish(msg)
    ros.spin_until(lambda: np.linalg.norm(odom[-1][1] - goal) < 0.03, 30, "the 0.5 m step flown", logs)
    assert "rejected" not in driver.output()
    assert driver.stop() == 0 and mpc.stop() == 0, logs()
