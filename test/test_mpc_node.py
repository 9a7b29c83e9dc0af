# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""mpc_node (mpc_guidance) as a separate process: closed loop with plant_node, live weights, bad input.

- The lockstep closed loop (plant_node + mpc_node, in a namespace) reaches the target and its
  episode cost equals the offline ``run_episode`` for the same weights; the weights chosen make
  the MPC take the constrained QP path on some steps (warm starts matter there), and a second
  episode after ``reset`` repeats the first exactly.
- Against an MPC alone, the test process publishes odometry and compares every answer with the
  core ``MPC`` run here.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from quad_mpc_ros.core.experiments.episode import PAPER_START, hover_state, run_episode
from quad_mpc_ros.core.control.mpc import MPC
from quad_mpc_ros.core.model.params import QuadParams
from quad_mpc_ros.core.control.weights import PAPER_LEARNED, TRIAL_AND_ERROR
from quad_mpc_ros.nodes import conversions, qos
from ros_helpers import _param_literal, node_command
from ros_node_helpers import Collector, Lifecycle, call, get_parameters, outputs, set_parameters

pytestmark = pytest.mark.ros

P = QuadParams()
DT_NS = conversions.seconds_to_ns(P.dt)
#: weights that make the MPC solve the constrained QP on some steps of the paper episode
QP_Q = np.array([512.0] * 3 + [1.0] * 9)
QP_R = np.ones(4)


def _status_values(msg: DiagnosticArray) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.status[0].values}


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.strip("[]").split(",")]


# ---- closed loop -------------------------------------------------------------------------
def test_lockstep_closed_loop_equals_offline_episode(ros):
    ns = ["-r", "__ns:=/uav7"]
    # the MPC and this test subscribe to odom: no step may go out before both are matched
    plant = ros.start_node("plant_node", params={"autostart": False, "max_steps": 150,
                                                "min_subscribers": 2}, ros_args=ns)
    mpc = ros.start_node("mpc_node", params={"use_sim_time": True, "q_weights": QP_Q.tolist(),
                                             "r_weights": QP_R.tolist(), "target": [0.0, 0.0, 0.0, 0.0]},
                         ros_args=ns)
    node = ros.node("probe")
    sent: dict[str, dict[int, int]] = {"odom": {}, "cmd": {}}

    def keep(kind):
        def cb(msg, info):  # publisher's source timestamp: odometry -> command latency
            sent[kind].setdefault(conversions.stamp_to_ns(msg.header.stamp), info["source_timestamp"])
            col[kind]._on(msg)
        return cb

    col = {"odom": Collector(node, Odometry, "/uav7/odom"),
           "cmd": Collector(node, WrenchStamped, "/uav7/cmd/wrench")}
    for kind in col:
        col[kind].sub.callback = keep(kind)
    status = Collector(node, DiagnosticArray, "/uav7/mpc/status")
    reset = node.create_client(Trigger, "/uav7/reset")
    Lifecycle(ros, node, "/uav7/quad_plant").configure()  # autostart false: topics come with configure
    ros.spin_until(lambda: all(c.connected() for c in col.values()) and status.connected()
                   and reset.service_is_ready(), 30, "nodes connected", outputs(plant, mpc))
    offline = run_episode(QP_Q, QP_R)
    assert "qp" in offline.methods

    costs = []
    for episode in range(2):
        for c in col.values():
            c.clear()
        for d in sent.values():
            d.clear()
        assert call(ros, reset, Trigger.Request()).success
        col["odom"].wait(ros, lambda c: len(c.by_stamp) >= 151, 60, "151 odometry messages",
                         outputs(plant, mpc))
        stamps = sorted(col["odom"].by_stamp)
        assert stamps == [k * DT_NS for k in range(151)]
        states = np.array([conversions.odometry_to_state(col["odom"].by_stamp[s]) for s in stamps])
        err = np.linalg.norm(states[1:, 0:3], axis=1)
        cost = float(np.sum(err**2))
        costs.append(cost)
        assert cost == pytest.approx(offline.cost, rel=1e-6)
        np.testing.assert_allclose(states, offline.states, atol=1e-8)
        assert err[-1] < 0.5  # reached the target
        # every step was answered (the plant advances on its command: the states above); the
        # probe may have missed the first commands of the first episode (the MPC's writer can
        # match the probe's reader after the probe sees it matched): the last one suffices
        ros.spin_until(lambda last=stamps[-2]: last in col["cmd"].by_stamp, 10, "the command of step 149")
        lat = np.array([sent["cmd"][s] - sent["odom"][s] for s in stamps[:-1] if s in sent["cmd"]]) * 1e-6
        loop = (sent["odom"][stamps[-1]] - sent["odom"][stamps[0]]) * 1e-9
        print(f"episode {episode}: cost {cost!r} (offline {offline.cost!r}), real-time factor "
              f"{15.0 / loop:.1f}, odom->cmd latency p50 {np.percentile(lat, 50):.2f} ms, "
              f"p99 {np.percentile(lat, 99):.2f} ms")
    assert costs[1] == costs[0]  # a reset starts an identical episode (warm start cleared)
    methods = {_status_values(m)["method"] for m in status.messages}
    assert {"closed_form", "qp"} <= methods


# ---- MPC alone ---------------------------------------------------------------------------
class MpcProbe:
    """The test side of an MPC-alone graph: publishes odometry/setpoints, collects answers."""

    def __init__(self, env, proc) -> None:
        self.env, self.proc = env, proc
        self.node = env.node("mpc_probe")
        self.odom_pub = self.node.create_publisher(Odometry, "odom", qos.CONTROL_QOS)
        self.setpoint_pub = self.node.create_publisher(PoseStamped, "setpoint", qos.MONITOR_QOS)
        self.cmd = Collector(self.node, WrenchStamped, "cmd/wrench")
        self.status = Collector(self.node, DiagnosticArray, "mpc/status")
        self.pert = Collector(self.node, Float64MultiArray, "mpc/perturbation", stamped=False)
        self.path = Collector(self.node, Path, "mpc/predicted_path")
        self._k = itertools.count(1)
        env.spin_until(
            lambda: self.odom_pub.get_subscription_count() > 0
            and self.setpoint_pub.get_subscription_count() > 0
            and all(c.connected() for c in (self.cmd, self.status, self.pert, self.path)),
            30, "mpc_node connected", outputs(proc),
        )

    def send(self, msg: Odometry) -> tuple[WrenchStamped, dict[str, str], DiagnosticStatus]:
        """Publish odometry with a new stamp; wait for its command and status."""
        ns = next(self._k) * DT_NS
        msg.header.stamp = conversions.ns_to_stamp(ns)
        answered = lambda: ns in self.cmd.by_stamp and ns in self.status.by_stamp  # noqa: E731
        for _ in range(10):  # the node subscribes best effort: re-send a lost message (a retry)
            self.odom_pub.publish(msg)
            try:
                self.env.spin_until(answered, 2.0, "command and status")
                break
            except AssertionError:
                continue
        self.env.spin_until(answered, 1.0, "command and status", outputs(self.proc))
        st = self.status.by_stamp[ns].status[0]
        return self.cmd.by_stamp[ns], _status_values(self.status.by_stamp[ns]), st

    def send_state(self, x: np.ndarray):
        return self.send(conversions.state_to_odometry(x, conversions.ns_to_stamp(0)))

    def set(self, **values):
        return set_parameters(self.env, self.node, "mpc_guidance", values)


@pytest.fixture(scope="module")
def mpc_alone(ros_module):
    proc = ros_module.start_node("mpc_node", params={"odom_timeout": 0.5, "max_setpoint_distance": 10.0})
    return MpcProbe(ros_module, proc)


@pytest.fixture
def probe(mpc_alone):
    """The shared probe, with the MPC back at the paper weights and the origin target."""
    res = mpc_alone.set(q_weights=PAPER_LEARNED.q.tolist(), r_weights=PAPER_LEARNED.r.tolist(),
                        target=[0.0, 0.0, 0.0, 0.0])
    assert all(r.successful for r in res)
    return mpc_alone


def _state() -> np.ndarray:
    x = hover_state(PAPER_START)
    x[3:6] = [0.05, -0.03, 0.2]
    x[6:9] = [0.4, -0.2, 0.1]
    x[9:12] = [0.02, 0.01, -0.03]
    return x


def _u(cmd: WrenchStamped) -> np.ndarray:
    return conversions.wrench_to_u(cmd, P.l)


def test_answer_matches_core_mpc(probe):
    x = _state()
    sol = MPC(P, PAPER_LEARNED.q, PAPER_LEARNED.r).solve(x, np.zeros(4))
    assert sol.method == "closed_form"  # no warm start involved: the answer is exact
    probe.pert.clear()
    cmd, values, st = probe.send_state(x)
    np.testing.assert_allclose(_u(cmd), sol.u, rtol=1e-9, atol=1e-9)
    assert cmd.header.frame_id == "base_link"
    assert st.level == DiagnosticStatus.OK and values["method"] == "closed_form"
    for key in ("status", "iterations", "solve_time", "stage_cost", "fallback_count", "stale"):
        assert key in values
    assert float(values["stage_cost"]) == pytest.approx(sol.stage_cost, rel=1e-9)
    assert values["stale"] == "false"
    probe.env.spin_until(lambda: probe.pert.messages, 10, "perturbation")
    g = probe.pert.messages[-1]
    dims = [(d.label, d.size, d.stride) for d in g.layout.dim]
    assert dims == [("step", 30, 120), ("input", 4, 4)]
    np.testing.assert_allclose(np.array(g.data).reshape(30, 4), sol.g, rtol=1e-9, atol=1e-9)
    ns = conversions.stamp_to_ns(cmd.header.stamp)
    probe.env.spin_until(lambda: ns in probe.path.by_stamp, 10, "predicted path")
    path = probe.path.by_stamp[ns]
    assert len(path.poses) == 30 and path.header.frame_id == "world"
    to_ns = conversions.stamp_to_ns
    assert to_ns(path.poses[0].header.stamp) == to_ns(cmd.header.stamp) + DT_NS
    pos = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses])
    np.testing.assert_allclose(pos, sol.predicted_states[:, 0:3], rtol=1e-9, atol=1e-9)


def test_live_weight_change_and_rejection(probe):
    x = _state()
    te = MPC(P, TRIAL_AND_ERROR.q, TRIAL_AND_ERROR.r).solve(x, np.zeros(4)).u
    paper = MPC(P, PAPER_LEARNED.q, PAPER_LEARNED.r).solve(x, np.zeros(4)).u
    assert not np.allclose(te, paper)
    res = probe.set(q_weights=TRIAL_AND_ERROR.q.tolist(), r_weights=TRIAL_AND_ERROR.r.tolist())
    assert all(r.successful for r in res)
    np.testing.assert_allclose(_u(probe.send_state(x)[0]), te, rtol=1e-9, atol=1e-9)
    bad = [
        ({"q_weights": [1.0, 2.0, 3.0]}, "12 entries"),
        ({"r_weights": [1.0, 1.0, 1.0]}, "4 entries"),
        ({"q_weights": [1.0] * 11 + [-1.0]}, ">= 0"),
        ({"r_weights": [1.0, math.nan, 1.0, 1.0]}, "finite"),
        ({"q_weights": [0.0] * 12}, "all zero"),
        ({"q_weights": "abc"}, "Wrong parameter type"),  # statically typed: DOUBLE_ARRAY
        # valid numbers, but yaw and its rate unpenalised with free torques: no stabilising law
        ({"q_weights": [1.0] * 5 + [0.0] + [1.0] * 5 + [0.0]}, "stabilising"),
    ]
    for values, reason in bad:
        (r,) = probe.set(**values)
        assert not r.successful and reason in r.reason, (values, r.reason)
    # the old (trial-and-error) weights stay, as parameters and in the solver
    got = get_parameters(probe.env, probe.node, "mpc_guidance", ["q_weights", "r_weights"])
    np.testing.assert_array_equal(got["q_weights"], TRIAL_AND_ERROR.q)
    np.testing.assert_allclose(_u(probe.send_state(x)[0]), te, rtol=1e-9, atol=1e-9)
    # integer lists are fine (e.g. from the command line)
    (r,) = probe.set(q_weights=[int(v) for v in PAPER_LEARNED.q])
    assert r.successful


@pytest.mark.parametrize("field, value", [
    ("position.x", math.nan), ("linear.z", math.inf), ("position.y", 1e6),
    ("orientation", (0.0, 0.0, 0.0, 0.0)), ("angular.x", 1e3),
])
def test_bad_odometry_gets_hover_command_and_is_reported(probe, field, value):
    msg = conversions.state_to_odometry(_state(), conversions.ns_to_stamp(0))
    if field == "orientation":
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = value
    else:
        part, attr = field.split(".")
        holder = msg.pose.pose.position if part == "position" else getattr(msg.twist.twist, part)
        setattr(holder, attr, value)
    before = probe.send_state(_state())[1]
    cmd, values, st = probe.send(msg)
    u = _u(cmd)
    assert np.all(np.isfinite(u))
    np.testing.assert_allclose(u, [P.hover_thrust, 0.0, 0.0, 0.0], atol=1e-12)
    assert st.level == DiagnosticStatus.WARN
    assert int(values["invalid_odom_count"]) == int(before["invalid_odom_count"]) + 1
    assert "invalid odometry" in values["last_problem"]
    # and the next good message is solved normally again
    assert probe.send_state(_state())[1]["method"] == "closed_form"


def test_status_goes_stale_when_odometry_stops(probe):
    probe.send_state(_state())
    probe.status.clear()

    def stale(c: Collector) -> bool:
        return any(m.status[0].level == DiagnosticStatus.STALE and _status_values(m)["stale"] == "true"
                   for m in c.messages)

    probe.status.wait(probe.env, stale, 10, "a stale status", outputs(probe.proc))
    last_odom = max(probe.cmd.by_stamp)
    for m in probe.status.messages:  # stamped with node time, never before the last odometry
        if m.status[0].level == DiagnosticStatus.STALE:
            assert conversions.stamp_to_ns(m.header.stamp) >= last_odom > 0
    assert probe.send_state(_state())[1]["stale"] == "false"


def _setpoint(pos, yaw: float = 0.0, frame: str = "world") -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in pos)
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def _until_status(probe: MpcProbe, x: np.ndarray, predicate, what: str) -> dict[str, str]:
    """Send odometry until its status satisfies ``predicate`` (setpoints travel on another topic)."""
    for _ in range(200):
        values = probe.send_state(x)[1]
        if predicate(values):
            return values
    raise AssertionError(f"no status with {what}: last {values}")


def test_setpoints_followed_clamped_or_rejected(probe):
    x = hover_state([0.0, 0.0, 1.0])
    probe.send_state(x)
    # a near setpoint is taken as is (position + yaw)
    probe.setpoint_pub.publish(_setpoint([1.0, 2.0, 3.0], yaw=0.5))
    v = _until_status(probe, x, lambda v: _floats(v["target"])[0] == 1.0, "the near setpoint")
    np.testing.assert_allclose(_floats(v["target"]), [1.0, 2.0, 3.0, 0.5], atol=1e-12)
    # a far one is clamped to max_setpoint_distance (10 m) from the vehicle, same direction
    probe.setpoint_pub.publish(_setpoint([100.0, 0.0, 1.0]))
    v = _until_status(probe, x, lambda v: _floats(v["target"])[0] > 5.0, "the clamped setpoint")
    np.testing.assert_allclose(_floats(v["target"]), [10.0, 0.0, 1.0, 0.0], atol=1e-9)
    assert "carrot" in v["last_problem"] and v["target_mode"] == "goal"
    np.testing.assert_allclose(_floats(v["goal"]), [100.0, 0.0, 1.0, 0.0], atol=1e-9)  # goal kept
    # non-finite or foreign-frame setpoints are rejected; the target stays
    n0 = int(v["rejected_setpoints"])
    probe.setpoint_pub.publish(_setpoint([math.nan, 0.0, 1.0]))
    v = _until_status(probe, x, lambda v: int(v["rejected_setpoints"]) == n0 + 1, "a rejection")
    probe.setpoint_pub.publish(_setpoint([2.0, 0.0, 1.0], frame="map"))
    v = _until_status(probe, x, lambda v: int(v["rejected_setpoints"]) == n0 + 2, "a rejection")
    assert "frame 'map'" in v["last_problem"]
    np.testing.assert_allclose(_floats(v["target"]), [10.0, 0.0, 1.0, 0.0], atol=1e-9)
    # last_problem clears when its condition clears: an accepted, near setpoint ends both
    probe.setpoint_pub.publish(_setpoint([2.0, 0.0, 1.0]))
    v = _until_status(probe, x, lambda v: _floats(v["target"])[0] == 2.0, "the new near setpoint")
    assert v["last_problem"] == ""


@pytest.mark.parametrize("name, value", [("q_weights", [1.0, 2.0]), ("horizon", 0), ("formulation", "banded"),
                                         ("estimator.max_force", -1.0)])
def test_invalid_startup_parameters_exit_nonzero(ros, name, value):
    argv = node_command("mpc_node") + ["--ros-args", "-p", f"{name}:={_param_literal(value)}"]
    res = ros.run(argv, timeout=60)
    text = res.stdout + res.stderr
    assert res.returncode == 1, text
    assert "invalid configuration" in text and name in text


def test_command_rate_answers_the_newest_odometry_from_a_timer(ros):
    """``command_rate`` > 0: a timer answers the newest odometry (taken serialised), once."""
    probe = MpcProbe(ros, ros.start_node("mpc_node", params={"command_rate": 5.0, "target": [0.0] * 4}))
    msg = conversions.state_to_odometry(_state(), conversions.ns_to_stamp(0))
    sent: list[int] = []
    for k in range(1, 41):  # ~40 messages over ~2 s: several per timer period
        msg.header.stamp = conversions.ns_to_stamp(k * DT_NS)
        probe.odom_pub.publish(msg)
        sent.append(k * DT_NS)
        ros.spin_for(0.05)  # the stream's pace, not a wait
    ros.spin_until(lambda: sent[-1] in probe.cmd.by_stamp, 10, "the newest odometry answered",
                   outputs(probe.proc))
    stamps = sorted(probe.cmd.by_stamp)
    assert set(stamps) <= set(sent) and 2 <= len(stamps) < len(sent) // 2
    # the same state each time, paper mode: every answer is the core MPC's for it
    want = MPC(P, PAPER_LEARNED.q, PAPER_LEARNED.r).solve(_state(), np.zeros(4)).u
    for ns in stamps:
        np.testing.assert_allclose(_u(probe.cmd.by_stamp[ns]), want, rtol=1e-9, atol=1e-9)


def test_latency_compensation_answers_the_state_predicted_by_the_odometry_age(ros):
    """``latency_compensation``: the node plans from the state predicted by the odometry's age
    on its clock (here clipped to ``max_latency``: the stamps are sim-time-small, the node's
    clock is wall time), as the core loop does; without it the answer is the plain MPC's."""
    from quad_mpc_ros.core.control.control_loop import GuidanceLoop, LatencyOptions
    from quad_mpc_ros.core.control.trajectory import GuidanceTarget

    params = {"latency_compensation": True, "compute_time": 0.0, "max_latency": 0.2, "target": [0.0] * 4}
    probe = MpcProbe(ros, ros.start_node("mpc_node", params=params))
    x = _state()
    cmd, _, _ = probe.send_state(x)  # stamped DT_NS: 0.1 s after the epoch
    source = GuidanceTarget(20.0, P.dt, P.horizon, "world")
    source.set_goal([0.0] * 4)
    twin = GuidanceLoop(MPC(P, PAPER_LEARNED.q, PAPER_LEARNED.r), source,
                        latency=LatencyOptions(enabled=True, compute_time=0.0, max_age=0.2))
    want = twin.step(x, x[6:9].tolist(), x[9:12].tolist(), DT_NS, now_ns=DT_NS + 10**12).u
    np.testing.assert_allclose(_u(cmd), want, rtol=1e-9, atol=1e-9)
    plain = MPC(P, PAPER_LEARNED.q, PAPER_LEARNED.r).solve(x, np.zeros(4)).u
    assert np.max(np.abs(_u(cmd) - plain)) > 1e-3  # 0.2 s ahead at 0.45 m/s: another answer
