# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""plant_node (quad_plant) as a separate process: lockstep stepping, reset, bad commands, realtime.

The test process plays the controller: it answers each odometry message with a wrench, and the
states the plant publishes are checked against core ``dynamics.step`` integrated here.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from quad_mpc_ros.core.model.dynamics import step as plant_step
from quad_mpc_ros.core.experiments.episode import hover_state
from quad_mpc_ros.core.model.params import QuadParams
from quad_mpc_ros.nodes import conversions, process, qos
from ros_helpers import _param_literal, node_command
from ros_node_helpers import Collector, Lifecycle, call, outputs, set_parameters

pytestmark = pytest.mark.ros

P = QuadParams()
DT_NS = conversions.seconds_to_ns(P.dt)


class Controller:
    """In-process stand-in for the MPC: answers odometry stamped k with ``command(k)``."""

    def __init__(self, node, command) -> None:
        self.command = command
        self.pub = node.create_publisher(WrenchStamped, "cmd/wrench", qos.CONTROL_QOS)
        self.odom = Collector(node, Odometry, "odom")
        self.odom.sub.callback = self._on_odom  # keep collecting, and answer
        self.answered: set[int] = set()

    def _on_odom(self, msg: Odometry) -> None:
        self.odom._on(msg)
        ns = conversions.stamp_to_ns(msg.header.stamp)
        k = ns // DT_NS
        u = self.command(k)
        if u is not None and ns not in self.answered:
            self.answered.add(ns)
            self.pub.publish(conversions.u_to_wrench(u, P.l, msg.header.stamp))

    def ready(self) -> bool:
        return self.odom.connected() and self.pub.get_subscription_count() > 0

    def states(self) -> dict[int, np.ndarray]:
        return {ns // DT_NS: conversions.odometry_to_state(m) for ns, m in self.odom.by_stamp.items()}


def _u(k: int) -> np.ndarray:
    """A varied, valid command sequence (N, N, N, N m)."""
    return np.array([P.hover_thrust + 0.5 * k, 0.01 * k, -0.02, 0.001 * (k + 1)])


def _expected(x0: np.ndarray, commands, substeps: int = 4) -> list[np.ndarray]:
    xs = [x0]
    for u in commands:
        xs.append(plant_step(xs[-1], u, P, P.dt, substeps))
    return xs


@pytest.mark.parametrize("executor", process.EXECUTORS)
def test_lockstep_steps_exactly_and_reset_restarts(ros, executor):
    ros.env[process.EXECUTOR_ENV] = executor  # events (default) and the single-threaded one
    start = [1.0, 2.0, 3.0]
    plant = ros.start_node("plant_node", params={
        "initial_position": start, "initial_yaw": 0.3, "max_steps": 4, "autostart": False})
    node = ros.node("controller")
    ctl = Controller(node, _u)
    clock = Collector(node, Clock, "/clock", stamped=False)
    reset = node.create_client(Trigger, "reset")
    Lifecycle(ros, node, "quad_plant").configure()  # autostart false: topics come with configure
    ros.spin_until(lambda: ctl.ready() and reset.service_is_ready() and clock.connected(), 20,
                   "plant connected", outputs(plant))
    res = call(ros, reset, Trigger.Request())
    assert res.success and "step 0" in res.message
    ctl.odom.wait(ros, lambda c: len(c.by_stamp) >= 5, 20, "5 lockstep steps", outputs(plant))
    got = ctl.states()
    assert sorted(got) == [0, 1, 2, 3, 4]  # paused after max_steps
    want = _expected(hover_state(start, 0.3), [_u(k) for k in range(4)])
    for k in range(5):
        np.testing.assert_allclose(got[k], want[k], rtol=0, atol=1e-12)
    # /clock is another topic: its message for a step may arrive just after that step's odom
    want_clock = {k * DT_NS for k in range(5)}
    ros.spin_until(lambda: want_clock <= {conversions.stamp_to_ns(m.clock) for m in clock.messages},
                   10, "/clock for steps 0..4", outputs(plant))
    first = ctl.odom.by_stamp[DT_NS]
    assert first.header.frame_id == "world" and first.child_frame_id == "base_link"

    # reset: new initial pose from the parameters, sim time and step counter back to 0
    bad = set_parameters(ros, node, "quad_plant", {"initial_position": [1.0, 2.0]})
    assert not bad[0].successful and "initial_position" in bad[0].reason
    ok = set_parameters(ros, node, "quad_plant", {"initial_position": [0.0, 0.0, 1.0]})
    assert ok[0].successful
    ctl.odom.clear()
    ctl.answered.clear()
    assert call(ros, reset, Trigger.Request()).success
    ctl.odom.wait(ros, lambda c: len(c.by_stamp) >= 5, 20, "5 steps after reset", outputs(plant))
    again = ctl.states()
    want = _expected(hover_state([0.0, 0.0, 1.0], 0.3), [_u(k) for k in range(4)])
    for k in range(5):
        np.testing.assert_allclose(again[k], want[k], rtol=0, atol=1e-12)


def test_non_finite_wrench_rejected_and_timeout_holds_last_command(ros):
    plant = ros.start_node("plant_node", params={
        "command_timeout": 0.3, "max_retries": 1, "autostart": False})
    node = ros.node("controller")
    u_a = np.array([P.hover_thrust + 2.0, 0.0, 0.05, 0.0])

    def command(k: int):
        if k == 0:
            return u_a
        if k == 1:
            return np.array([math.nan, 0.0, 0.0, 0.0])  # rejected by the plant
        return None  # stay silent: the plant must time out and hold u_a

    ctl = Controller(node, command)
    diag = Collector(node, DiagnosticArray, "/diagnostics", stamped=False)

    def diag_counts(c: Collector) -> tuple[int, int] | None:
        """(rejected_commands, timeouts) of the latest plant diagnostics, None before any."""
        if not c.messages:
            return None
        values = {kv.key: kv.value for kv in c.messages[-1].status[0].values}
        return int(values["rejected_commands"]), int(values["timeouts"])

    reset = node.create_client(Trigger, "reset")
    Lifecycle(ros, node, "quad_plant").configure()  # autostart false: topics come with configure
    ros.spin_until(lambda: ctl.ready() and reset.service_is_ready(), 20, "plant connected", outputs(plant))
    assert call(ros, reset, Trigger.Request()).success
    ctl.odom.wait(ros, lambda c: 2 * DT_NS in c.by_stamp, 20, "step 2 after the time-out", outputs(plant))
    got = ctl.states()
    want = _expected(hover_state((-5.0, -4.5, -6.5)), [u_a, u_a])
    np.testing.assert_allclose(got[2], want[2], rtol=0, atol=1e-12)
    assert all(np.all(np.isfinite(x)) for x in got.values())
    # step 1 was offered again (retry) before the plant went on
    assert sum(conversions.stamp_to_ns(m.header.stamp) == DT_NS for m in ctl.odom.messages) >= 2
    # the plant's /diagnostics counts the rejection and the time-out (hold of u_a)
    # (>= : the silent controller times out later steps too, and a retry of step 1 gets NaN again)
    diag.wait(ros, lambda c: min(diag_counts(c) or (0, 0)) >= 1, 10,
              "rejected_commands and timeouts on /diagnostics", outputs(plant))
    # liveness: the lockstep timer (every <= 0.05 s) is a callback of the node
    last = {kv.key: kv.value for kv in diag.messages[-1].status[0].values}
    assert 0.0 <= float(last["last_callback_age_s"]) < 5.0


def test_step_held_until_enough_subscribers(ros):
    plant = ros.start_node("plant_node", params={"min_subscribers": 2, "max_steps": 2})
    node = ros.node("controller")
    ctl = Controller(node, _u)  # one odom subscriber: step 0 must wait
    ros.spin_until(ctl.ready, 20, "plant connected", outputs(plant))
    plant.wait_output("holding step 0 until odom has 2 subscribers")
    assert not ctl.odom.messages
    late = Collector(node, Odometry, "/odom")  # the second one: e.g. a recorder
    late.wait(ros, lambda c: 2 * DT_NS in c.by_stamp, 20, "steps 0..2", outputs(plant))
    assert sorted(late.by_stamp) == [0, DT_NS, 2 * DT_NS]  # it missed nothing


def _log_time(line: str) -> float:
    """Seconds of an rcutils console line ``[LEVEL] [seconds.nanos] [name]: ...``."""
    return float(re.search(r"\[(\d+\.\d+)\]", line).group(1))


def test_realtime_stale_command_falls_back_to_hover(ros):
    dt = 0.05
    plant = ros.start_node("plant_node", params={
        "mode": "realtime", "dt": dt, "command_timeout": 0.3, "initial_position": [0.0, 0.0, 1.0]})
    node = ros.node("controller")
    odom = Collector(node, Odometry, "odom")
    pub = node.create_publisher(WrenchStamped, "cmd/wrench", qos.CONTROL_QOS)
    ros.spin_until(lambda: odom.connected() and pub.get_subscription_count() > 0, 20,
                   "plant connected", outputs(plant))
    # no command at all: the safe command (hover thrust) holds the vehicle where it is
    odom.wait(ros, lambda c: len(c.messages) >= 5, 20, "odometry")
    for m in odom.messages:
        np.testing.assert_allclose(conversions.odometry_to_state(m)[0:3], [0.0, 0.0, 1.0], atol=1e-9)
        assert m.header.stamp.sec > 0  # realtime: stamped with the node's (wall) clock
    # climb while commands stream in
    up = np.array([P.hover_thrust + 5.0, 0.0, 0.0, 0.0])
    timer = node.create_timer(
        dt / 2, lambda: pub.publish(conversions.u_to_wrench(up, P.l, node.get_clock().now().to_msg())))
    odom.wait(ros, lambda c: conversions.odometry_to_state(c.messages[-1])[8] > 0.2, 20, "climbing")
    timer.cancel()
    node.destroy_timer(timer)
    # commands stop: after command_timeout the plant falls back to hover thrust (drag only)
    ros.spin_until(lambda: plant.output().count("applying hover thrust") >= 2, 20, "stale fallback",
                   outputs(plant))
    line = [ln for ln in plant.output().splitlines() if "applying hover thrust" in ln][-1]
    t_stale = _log_time(line)
    after = lambda c: [m for m in c.messages if conversions.stamp_to_ns(m.header.stamp) * 1e-9 > t_stale + dt]  # noqa: E731
    odom.wait(ros, lambda c: len(after(c)) >= 4, 20, "odometry after the fallback")
    zd = [conversions.odometry_to_state(m)[8] for m in after(odom)[:4]]
    assert zd[0] > 0
    assert all(b < a for a, b in zip(zd, zd[1:], strict=False)), zd  # decelerating: hover thrust, drag only


def test_realtime_odom_rate_with_jitter_and_dropout_flies_with_the_mpc(ros):
    """plant_node realtime at odom_rate 50 Hz, +-50 % jitter, 10 % drop-out, with mpc_node
    offset-free on the node clock: odometry comes at about 45 Hz (50 less the lost tenth;
    generous bounds for a loaded machine), its intervals vary (stamps are the sample times),
    every command is finite and the vehicle reaches a setpoint 0.5 m away."""
    start, goal = [0.0, 0.0, 1.0], [0.5, 0.0, 1.0, 0.0]
    plant = ros.start_node("plant_node", params={
        "mode": "realtime", "odom_rate": 50.0, "odom_jitter": 0.5, "odom_dropout": 0.1, "odom_seed": 3,
        "initial_position": start})
    mpc = ros.start_node("mpc_node", params={"use_sim_time": False, "offset_free": True, "target": goal,
                                             "publish_path": False, "publish_markers": False})
    node = ros.node("probe")
    odom = Collector(node, Odometry, "odom")
    cmd = Collector(node, WrenchStamped, "cmd/wrench")
    ros.spin_until(lambda: odom.connected() and cmd.connected(), 30, "plant and mpc connected",
                   outputs(plant, mpc))
    plant.wait_output("odometry at 50 Hz (jitter 0.5, drop-out 0.1, seed 3)")

    def reached(c: Collector) -> bool:
        return len(c.messages) > 150 and bool(
            np.linalg.norm(conversions.odometry_to_state(c.messages[-1])[0:3] - goal[0:3]) < 0.1)

    odom.wait(ros, reached, 25, "the setpoint reached", outputs(plant, mpc))
    stamps = np.array(sorted(conversions.stamp_to_ns(m.header.stamp) for m in odom.messages)) * 1e-9
    h = np.diff(stamps)
    rate = len(h) / (stamps[-1] - stamps[0])
    print(f"odometry: {len(stamps)} messages at {rate:.1f} Hz, intervals {h.min():.4f}..{h.max():.4f} s")
    assert 25.0 < rate < 60.0
    assert h.min() > 0.0 and h.std() > 0.2 * h.mean()  # jitter and drop-out: far from a steady 20 ms
    assert h.min() < 0.017 and h.max() > 0.035
    u = np.array([conversions.wrench_to_u(m, P.l) for m in cmd.messages])
    assert len(u) > 100 and np.all(np.isfinite(u))
    # reset: back at the start, the schedule restarted, the stream goes on
    n = len(odom.messages)
    assert call(ros, node.create_client(Trigger, "reset"), Trigger.Request()).success
    odom.wait(ros, lambda c: len(c.messages) > n + 10, 10, "odometry after the reset", outputs(plant))
    after = [conversions.odometry_to_state(m)[0:3] for m in odom.messages[n:]]
    assert min(np.linalg.norm(x - start) for x in after) < 0.05
    assert plant.running() and mpc.running()


def test_realtime_odom_latency_arrives_late_and_compensation_flies_the_step(ros):
    """``odom_latency`` 0.1 s at odom_rate 10: every sample reaches a reader one period after
    its stamp (its sample time). mpc_node with ``latency_compensation`` predicts over that age
    and flies a 1 m step with it; without compensation this latency loses the step (in one
    process, qball2 at 10 Hz with 100 ms: 0.66 m off, 71° of tilt; docs/results.md)."""
    start, goal = [0.0, 0.0, 1.0], [1.0, 0.0, 1.0, 0.0]
    plant = ros.start_node("plant_node", params={
        "mode": "realtime", "odom_rate": 10.0, "odom_latency": 0.1, "initial_position": start})
    mpc = ros.start_node("mpc_node", params={
        "use_sim_time": False, "offset_free": True, "target": goal, "latency_compensation": True,
        "publish_path": False, "publish_markers": False})
    node = ros.node("probe")
    odom = Collector(node, Odometry, "odom")
    ages: list[float] = []
    odom.sub.callback = lambda m: (odom._on(m), ages.append(
        (node.get_clock().now().nanoseconds - conversions.stamp_to_ns(m.header.stamp)) * 1e-9))
    ros.spin_until(odom.connected, 30, "plant connected", outputs(plant, mpc))
    plant.wait_output("1 samples (0.1 s) late")

    def state(m: Odometry) -> np.ndarray:
        return conversions.odometry_to_state(m)

    def settled(c: Collector) -> bool:  # the last second within 5 cm of the goal
        tail = c.messages[-10:]
        return len(c.messages) > 30 and all(np.linalg.norm(state(m)[0:3] - goal[0:3]) < 0.05 for m in tail)

    odom.wait(ros, settled, 40, "the step flown", outputs(plant, mpc))
    a = np.array(ages[1:])
    print(f"odometry age p50 {np.median(a) * 1e3:.1f} ms, min {a.min() * 1e3:.1f}, max {a.max() * 1e3:.1f}")
    # Each sample leaves with the first sample taken at least half a period after it (DelayLine):
    # one period at a steady rate, never less than half of one, also after a stall whose
    # catch-up tick follows the late one by 1 ns (when the line counted samples, that sent one
    # 2 ms old in CI). On time, without odom_latency, the age is about a millisecond.
    assert a.min() > 0.049 and 0.095 < np.median(a) < 0.13  # a period late, each of them
    tilt = max(math.degrees(math.hypot(*state(m)[3:5])) for m in odom.messages)
    assert tilt < 15.0, tilt  # on time the step tilts 4.5°; uncompensated it flips
    assert plant.running() and mpc.running()


@pytest.mark.parametrize("params, text", [
    ({"odom_rate": 50.0}, "'odom_rate' applies to realtime mode only"),
    ({"mode": "realtime", "odom_jitter": 0.5}, "'odom_jitter' needs odom_rate > 0"),
    ({"mode": "realtime", "odom_rate": 50.0, "odom_dropout": 0.95}, "'odom_dropout' must be in [0, 0.9]"),
    ({"mode": "realtime", "odom_rate": -5.0}, "'odom_rate' must be >= 0"),
])
def test_bad_odometry_schedules_exit_nonzero(ros, params, text):
    argv = node_command("plant_node") + ["--ros-args"]
    for name, value in params.items():
        argv += ["-p", f"{name}:={_param_literal(value)}"]
    res = ros.run(argv, timeout=60)
    out = res.stdout + res.stderr
    assert res.returncode == 1, out
    assert "invalid configuration" in out and text in out


def test_unknown_executor_exits_nonzero(ros):
    ros.env[process.EXECUTOR_ENV] = "bogus"
    res = ros.run(node_command("plant_node"), timeout=60)
    assert res.returncode == 1, res.stdout + res.stderr
    assert process.EXECUTOR_ENV in res.stdout + res.stderr


@pytest.mark.parametrize(
    "name, value",
    [("mode", "bogus"), ("initial_position", [1.0, 2.0]), ("wind_force", [1.0, 2.0])],
)
def test_invalid_parameters_exit_nonzero(ros, name, value):
    argv = node_command("plant_node") + ["--ros-args", "-p", f"{name}:={_param_literal(value)}"]
    res = ros.run(argv, timeout=60)
    assert res.returncode == 1, res.stdout + res.stderr
    text = res.stdout + res.stderr
    assert "invalid configuration" in text and name in text
