# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""mcap_io.replay_schedule: what the replay publishes where, when, and when it starts (ROS-free)."""
from __future__ import annotations

import pytest
from test_mcap_io import TYPES, sample_messages

from quad_mpc_ros.mcap_io.qos import DURABILITY, RELIABILITY, make_profile
from quad_mpc_ros.mcap_io.reader import LogReader
from quad_mpc_ros.mcap_io.replay_schedule import (
    PlaybackTimeline,
    ReplayTopic,
    next_wait,
    plan_replay,
    subscriber_wait,
)
from quad_mpc_ros.mcap_io.replay_settings import ReplaySettings
from quad_mpc_ros.mcap_io.writer import McapLogWriter

REL, BE = RELIABILITY["reliable"], RELIABILITY["best_effort"]
TL, VOL = DURABILITY["transient_local"], DURABILITY["volatile"]


@pytest.fixture
def recorded(tmp_path):
    """A log's topics: the sample topics (reliable), /clock, a latched /map, a mixed-QoS /scan."""
    from rclpy.serialization import serialize_message

    path = tmp_path / "log.mcap"
    with McapLogWriter(path) as writer:
        for topic, type_name in TYPES.items():
            writer.add_topic(topic, type_name, [make_profile()])
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", [make_profile()])
        writer.add_topic("/map", "std_msgs/msg/String", [make_profile(durability=TL)])
        writer.add_topic("/scan", "std_msgs/msg/String",
                         [make_profile(durability=TL), make_profile(reliability=BE, durability=TL)])
        for k in range(3):
            for topic, msg in sample_messages(k).items():
                writer.write(topic, serialize_message(msg), 1000 + k)
    return LogReader(path).topics


def test_plan_selects_remaps_and_offers_the_recorded_qos(recorded):
    s = ReplaySettings("x", topics=("/odom", "/map", "/scan", "/clock"), remap={"/odom": "/v/odom"})
    plan = plan_replay(recorded, s)
    assert not plan.clock_dropped
    by_source = {t.source: t for t in plan.topics}
    assert list(by_source) == [t for t in recorded if t in s.topics]  # recorded order kept
    assert by_source["/odom"] == ReplayTopic("/odom", "/v/odom", TYPES["/odom"], REL, VOL, 3)
    assert (by_source["/map"].reliability, by_source["/map"].durability) == (REL, TL)  # stays latched
    assert (by_source["/scan"].reliability, by_source["/scan"].durability) == (BE, TL)
    assert by_source["/clock"].target == "/clock"


def test_plan_drops_the_recorded_clock_when_publishing_the_log_time(recorded):
    plan = plan_replay(recorded, ReplaySettings("x", publish_clock=True, exclude=("/map", "/scan")))
    assert plan.clock_dropped
    assert {t.source for t in plan.topics} == set(TYPES)
    assert plan_replay(recorded, ReplaySettings("x", topics=("/nothing",))).topics == ()


def test_timeline_divides_recorded_intervals_by_the_rate():
    line = PlaybackTimeline(wall0_s=50.0, log0_ns=2_000_000_000, rate=4.0)
    assert line.due(2_000_000_000) == 50.0
    assert line.due(3_000_000_000) == pytest.approx(50.25)  # 1 s of log at 4x
    assert line.log_time_at(50.25) == 3_000_000_000
    for wall in (50.0, 50.1, 51.7):  # the /clock shown between messages inverts due()
        assert line.due(line.log_time_at(wall)) == pytest.approx(wall, abs=1e-9)


def test_next_wait_sleeps_to_the_message_or_one_clock_period():
    assert next_wait(10.0, 10.0, None) is None and next_wait(10.5, 10.0, 0.01) is None
    assert next_wait(10.0, 10.3, None) == pytest.approx(0.3)
    assert next_wait(10.0, 10.3, 0.01) == pytest.approx(0.01)
    assert next_wait(10.0, 10.004, 0.01) == pytest.approx(0.004)


def test_subscriber_wait_starts_waits_or_gives_up():
    counts = {"/odom": 1, "/cmd": 0}
    assert subscriber_wait(counts, 0, 0.0, 1.0).action == "start"  # wait turned off
    waiting = subscriber_wait(counts, 1, 0.5, 1.0)
    assert waiting.action == "wait" and waiting.missing == ("/cmd",)
    late = subscriber_wait(counts, 1, 1.0, 1.0)
    assert late.action == "give_up" and late.missing == ("/cmd",)
    assert subscriber_wait({"/odom": 2, "/cmd": 1}, 1, 5.0, 1.0).action == "start"
    assert subscriber_wait({"/odom": 2, "/cmd": 1}, 2, 0.0, 1.0).missing == ("/cmd",)
