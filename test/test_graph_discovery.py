# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""mcap_io.graph_discovery: the recorder's settle gate and per-topic QoS plan (ROS-free)."""
from __future__ import annotations

import pytest

from quad_mpc_ros.mcap_io.graph_discovery import (
    GraphSettler,
    TopicPlan,
    pick_type_hash,
    plan_topic,
    policy_label,
    widen_policy,
)
from quad_mpc_ros.mcap_io.qos import DURABILITY, RELIABILITY, make_profile

REL, BE = RELIABILITY["reliable"], RELIABILITY["best_effort"]
TL, VOL = DURABILITY["transient_local"], DURABILITY["volatile"]


def test_settler_waits_for_a_quiet_graph():
    gate = GraphSettler(1.0, started_s=100.0)
    a, b = frozenset({("/odom", 1)}), frozenset({("/odom", 1), ("/cmd", 1)})
    assert not gate.update(a, 100.0)
    assert not gate.update(a, 100.9)
    assert not gate.update(b, 101.0)  # a new publisher restarts the quiet period
    assert not gate.update(b, 101.99)
    assert gate.update(b, 102.0)
    assert gate.update(frozenset(), 102.1)  # settled for good


def test_settler_gives_up_after_five_settle_times_of_a_changing_graph():
    gate = GraphSettler(0.5, started_s=0.0)
    t, k = 0.0, 0
    while not gate.update(frozenset({("/t", k)}), t):
        t, k = t + 0.25, k + 1  # changes faster than the settle time
    assert t == pytest.approx(2.5)


def test_settler_off_and_bad_time():
    assert GraphSettler(0.0, 5.0).settled
    with pytest.raises(ValueError, match="settle_time"):
        GraphSettler(-0.1, 0.0)


def test_plan_topic_subscribes_with_the_offered_qos():
    assert plan_topic(None, []) == TopicPlan("skip")  # subscribers only: nothing to match
    latched = [make_profile(reliability=REL, durability=TL)]
    assert plan_topic(None, latched) == TopicPlan("subscribe", (REL, TL))
    mixed = latched + [make_profile(reliability=BE, durability=VOL)]
    assert plan_topic(None, mixed) == TopicPlan("subscribe", (BE, VOL))


def test_plan_topic_only_ever_weakens_a_subscription():
    assert plan_topic((REL, TL), [make_profile(reliability=REL, durability=TL)]).action == "keep"
    weaker = plan_topic((REL, TL), [make_profile(reliability=BE, durability=TL)])
    assert weaker == TopicPlan("resubscribe", (BE, TL))
    # a best-effort subscription stays one when only reliable publishers remain
    reliable = [make_profile(reliability=REL, durability=TL)]
    assert plan_topic((BE, VOL), reliable) == TopicPlan("keep", (BE, VOL))
    assert widen_policy((REL, VOL), (BE, TL)) == (BE, VOL)


def test_policy_label_uses_rclpy_policy_names():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    for rel in (REL, BE):
        for dur in (TL, VOL):
            expected = f"{ReliabilityPolicy(rel).name.lower()}, {DurabilityPolicy(dur).name.lower()}"
            assert policy_label((rel, dur)) == expected


def test_pick_type_hash_prefers_a_rihs_hash_of_the_recorded_type():
    endpoints = [("std_msgs/msg/String", "TypeHash(version=0)"), ("a/msg/B", "RIHS01_bbb"),
                 ("std_msgs/msg/String", "RIHS01_aaa")]
    assert pick_type_hash(endpoints, "std_msgs/msg/String") == "RIHS01_aaa"
    assert pick_type_hash(endpoints[:1], "std_msgs/msg/String") == ""
