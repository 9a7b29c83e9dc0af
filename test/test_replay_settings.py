# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""mcap_io.replay_settings: the replay's parameters and command line (ROS-free)."""
from __future__ import annotations

import pytest

from quad_mpc_ros.mcap_io.replay_settings import (
    DEFAULT_EXCLUDE,
    PARAMETER_DEFAULTS,
    ReplaySettings,
    cli_values,
    parse_remaps,
    split_ros_args,
)


def raw(**changes):
    p = {k: ([] if v is None else v) for k, v in PARAMETER_DEFAULTS.items()}
    p.update(changes)
    return p


def test_parse_remaps_makes_names_absolute():
    assert parse_remaps(["odom:=/vehicle/odom", " /a := b "]) == {"/odom": "/vehicle/odom", "/a": "/b"}
    for bad in ("odom", ":=x", "x:=", "x:= "):
        with pytest.raises(ValueError, match="remap: expected 'old:=new'"):
            parse_remaps([bad])


def test_split_ros_args_keeps_plain_remaps_for_the_replay():
    argv = ["replay_node", "log.mcap", "--ros-args", "-p", "rate:=2", "-r", "a:=b", "--",
            "--remap", "odom:=x"]
    plain, ros = split_ros_args(argv)
    assert plain == ["log.mcap", "--remap", "odom:=x"]
    assert ros == ["replay_node", "--ros-args", "-p", "rate:=2", "-r", "a:=b", "--"]


def test_cli_values_only_what_was_given():
    assert cli_values([]) == {}
    got = cli_values(["log.mcap", "--rate", "4", "--loop", "--topics", "/a", "/b", "--remap", "x:=y",
                      "--remap", "p:=q", "--clock", "--allow-truncated"])
    assert got == {"input": "log.mcap", "rate": 4.0, "loop": True, "topics": ["/a", "/b"],
                   "remap": ["x:=y", "p:=q"], "publish_clock": True, "allow_truncated": True}
    with pytest.raises(SystemExit) as exc:
        cli_values(["--rate", "fast"])
    assert exc.value.code == 2


def test_settings_from_parameters():
    s = ReplaySettings.from_parameters(raw(input="l.mcap", topics=["odom"], remap=["odom:=v/odom"]))
    assert s.topics == ("/odom",) and s.exclude == DEFAULT_EXCLUDE and s.remap == {"/odom": "/v/odom"}
    assert s.selection.wants("/odom") and not s.selection.wants("/cmd")
    assert not ReplaySettings("l.mcap").selection.wants("/rosout")
    assert ReplaySettings("l.mcap").selection.wants("/_hidden")  # replay does not skip hidden ones


@pytest.mark.parametrize("changes, message", [
    ({"input": ""}, "input: no MCAP file given"),
    ({"rate": 0.0}, "rate: must be > 0"),
    ({"rate": float("nan")}, "rate: must be > 0"),
    ({"clock_rate": -1.0}, "clock_rate: must be > 0 Hz"),
    ({"qos_depth": 0}, "qos_depth: must be > 0"),
    ({"wait_for_subscribers": -1}, "wait_for_subscribers: must be >= 0"),
    ({"remap": ["nope"]}, "remap: expected"),
])
def test_bad_settings_name_the_parameter(changes, message):
    with pytest.raises(ValueError, match=message):
        ReplaySettings.from_parameters(raw(**{"input": "l.mcap", **changes}))
