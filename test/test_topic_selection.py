# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""mcap_io.topic_selection: the recorder's and the replay's topic choice (ROS-free)."""
from __future__ import annotations

import pytest

from quad_mpc_ros.mcap_io.topic_selection import (
    TopicSelection,
    absolute_name,
    absolute_pattern,
    is_hidden,
    is_pattern,
    matches,
)


def test_matches_exact_names_and_fnmatch_patterns():
    assert matches("/fala/weights", ["/fala/*"])
    assert matches("/odom", ["/cmd", "/odom"])
    assert not matches("/odometry", ["/odom"])  # exact, not a prefix
    assert not matches("/Odom", ["/odom"])  # case-sensitive, as ROS names
    assert matches("/uav1/odom", ["/uav?/odom"]) and not matches("/uav12/odom", ["/uav?/odom"])
    assert not matches("/odom", [])


@pytest.mark.parametrize("name", ["/a", "/_hidden", "/a/_b/c", "/a_b", "/_", "a/__x", "/"])
def test_is_hidden_agrees_with_rclpy(name):
    from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

    assert is_hidden(name) == topic_or_service_is_hidden(name)


def test_patterns_are_made_absolute_from_the_root():
    assert is_pattern("fala/*") and is_pattern("/a?") and is_pattern("/x[12]") and not is_pattern("/odom")
    assert absolute_pattern("fala/*") == "/fala/*"
    assert absolute_pattern("~/x*") == "/x*"
    assert absolute_pattern("/abs/*") == "/abs/*"
    assert absolute_name("odom") == "/odom" and absolute_name("//odom") == "/odom"


def test_selection_topics_exclude_and_hidden():
    everything = TopicSelection(include_hidden=False)
    assert everything.wants("/odom") and not everything.wants("/_private/x")
    chosen = TopicSelection(topics=("/odom", "/_private/x", "/fala/*"), exclude=("/fala/debug",),
                            include_hidden=False)
    assert chosen.wants("/odom") and chosen.wants("/fala/weights")
    assert not chosen.wants("/cmd/wrench")  # not selected
    assert not chosen.wants("/fala/debug")  # excluded wins over selected
    assert chosen.wants("/_private/x")  # hidden, but named exactly
    assert not TopicSelection(topics=("/_private/*",), include_hidden=False).wants("/_private/y")
    assert TopicSelection(topics=("/_private/*",), include_hidden=True).wants("/_private/y")
    assert not TopicSelection(exclude=("/rosout",)).wants("/rosout")
