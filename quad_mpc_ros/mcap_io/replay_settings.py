# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The replay's validated parameters and its command line (``replay_node LOG.mcap --rate R``).

No rclpy import: :func:`cli_values` returns plain values that the node turns into parameter
overrides; :class:`ReplaySettings` raises a ConfigError (a ValueError) naming the bad parameter.
"""
from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..core.errors import ConfigError
from .topic_selection import TopicSelection, absolute_name

DEFAULT_EXCLUDE = ("/rosout", "/parameter_events")

# ROS parameter defaults (floats accept integer overrides; None = empty string array)
PARAMETER_DEFAULTS: dict[str, Any] = {
    "input": "",
    "rate": 1.0,
    "loop": False,
    "topics": None,
    "exclude": list(DEFAULT_EXCLUDE),
    "remap": None,
    "publish_clock": False,
    "clock_rate": 100.0,
    "qos_depth": 100,
    "wait_for_subscribers": 1,
    "wait_timeout": 10.0,
    "allow_truncated": False,
    "exit_when_done": True,
}


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    """``["old:=new", ...]`` -> ``{"/old": "/new"}`` (names made absolute).

    ConfigError (a ValueError) naming ``remap`` for an item without ``:=`` or with an empty side.
    """
    out: dict[str, str] = {}
    for item in items:
        old, sep, new = str(item).partition(":=")
        old, new = old.strip(), new.strip()
        if not sep or not old or not new:
            raise ConfigError(f"remap: expected 'old:=new', got {item!r}")
        out[absolute_name(old)] = absolute_name(new)
    return out


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``argv`` -> (plain arguments, program name + ``--ros-args ... [--]`` sections).

    Done by hand rather than with ``rclpy.utilities.remove_ros_args``, which would also
    swallow a plain ``old:=new`` (the deprecated remap syntax) meant for ``--remap``.
    """
    plain: list[str] = []
    ros: list[str] = list(argv[:1])
    in_ros = False
    for token in argv[1:]:
        if token == "--ros-args":
            in_ros = True
            ros.append(token)
        elif in_ros and token == "--":
            in_ros = False
            ros.append(token)
        elif in_ros:
            ros.append(token)
        else:
            plain.append(token)
    return plain, ros


def cli_values(argv: Sequence[str]) -> dict[str, Any]:
    """Parameter values given by the plain arguments ``LOG.mcap --rate R --loop ...``
    (``argv`` without the program name); only those given. argparse errors raise SystemExit(2).
    """
    parser = argparse.ArgumentParser(prog="replay_node", description="Replay an MCAP log into ROS.")
    parser.add_argument("input", nargs="?", help="MCAP file to replay")
    parser.add_argument("--rate", type=float, help="playback speed factor (> 0)")
    parser.add_argument("--loop", action="store_true", default=None, help="repeat until stopped")
    parser.add_argument("--topics", nargs="+", help="only these topics")
    parser.add_argument("--exclude", nargs="+", help="not these topics")
    parser.add_argument("--remap", action="append", metavar="OLD:=NEW", help="publish OLD on NEW")
    parser.add_argument("--clock", action="store_true", default=None, help="publish /clock from the log")
    parser.add_argument("--allow-truncated", action="store_true", default=None)
    ns = parser.parse_args(list(argv))
    values: dict[str, Any] = {
        "input": ns.input, "rate": ns.rate, "loop": ns.loop, "topics": ns.topics,
        "exclude": ns.exclude, "remap": ns.remap, "publish_clock": ns.clock,
        "allow_truncated": ns.allow_truncated,
    }
    return {k: v for k, v in values.items() if v is not None}


@dataclass(frozen=True)
class ReplaySettings:
    """Validated replay parameters (see ``nodes/replay_node``); times in s, rates in Hz."""

    input: str
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] = ()
    exclude: tuple[str, ...] = DEFAULT_EXCLUDE
    remap: dict[str, str] = field(default_factory=dict)
    publish_clock: bool = False
    clock_rate: float = 100.0
    qos_depth: int = 100
    wait_for_subscribers: int = 1
    wait_timeout: float = 10.0
    allow_truncated: bool = False
    exit_when_done: bool = True

    def __post_init__(self) -> None:
        if not self.input:
            raise ConfigError("input: no MCAP file given (replay_node LOG.mcap, or -p input:=LOG.mcap)")
        if not self.rate > 0.0:
            raise ConfigError(f"rate: must be > 0, got {self.rate}")
        if not self.clock_rate > 0.0:
            raise ConfigError(f"clock_rate: must be > 0 Hz, got {self.clock_rate}")
        if self.qos_depth <= 0:
            raise ConfigError(f"qos_depth: must be > 0, got {self.qos_depth}")
        if self.wait_for_subscribers < 0:
            raise ConfigError(f"wait_for_subscribers: must be >= 0, got {self.wait_for_subscribers}")

    @property
    def selection(self) -> TopicSelection:
        """The recorded topics to replay (hidden topics are not special here)."""
        return TopicSelection(self.topics, self.exclude, include_hidden=True)

    @classmethod
    def from_parameters(cls, v: Mapping[str, Any]) -> ReplaySettings:
        """Settings from raw parameter values (keys of PARAMETER_DEFAULTS, arrays may be
        ``[]``). Raises ConfigError (a ValueError) naming the bad parameter."""
        try:
            return cls(
                input=str(v["input"]),
                rate=float(v["rate"]),
                loop=bool(v["loop"]),
                topics=tuple(absolute_name(t) for t in v["topics"]),
                exclude=tuple(absolute_name(t) for t in v["exclude"]),
                remap=parse_remaps(v["remap"]),
                publish_clock=bool(v["publish_clock"]),
                clock_rate=float(v["clock_rate"]),
                qos_depth=int(v["qos_depth"]),
                wait_for_subscribers=int(v["wait_for_subscribers"]),
                wait_timeout=float(v["wait_timeout"]),
                allow_truncated=bool(v["allow_truncated"]),
                exit_when_done=bool(v["exit_when_done"]),
            )
        except TypeError as exc:
            raise ConfigError(f"bad parameter: {exc}") from None
