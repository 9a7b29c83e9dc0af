# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""mcap_io.recorder_settings: the recorder's parameters and default output name (ROS-free)."""
from __future__ import annotations

from datetime import datetime
from pathlib import Path

import pytest

from quad_mpc_ros.mcap_io.recorder_settings import (
    PARAMETER_DEFAULTS,
    RecorderSettings,
    default_output_path,
)


def raw(**changes):
    p = {k: ([] if v is None else v) for k, v in PARAMETER_DEFAULTS.items()}
    p.update(changes)
    return p


def test_defaults_build_a_writer_and_timers(tmp_path):
    s = RecorderSettings.from_parameters(raw(output=str(tmp_path / "x.mcap")), ("/odom",), ("/rosout",))
    assert s.output == tmp_path / "x.mcap" and s.topics == ("/odom",) and s.exclude == ("/rosout",)
    assert s.writer.chunk_size == 1024 * 1024 and s.writer.compression == "zstd"
    assert s.poll_period == 0.25
    fast = RecorderSettings.from_parameters(raw(output="o.mcap", chunk_interval=0.2))
    assert fast.poll_period == pytest.approx(0.05)  # a quarter of the chunk interval


@pytest.mark.parametrize("name, value, message", [
    ("qos_depth", 0, "qos_depth: must be > 0"),
    ("chunk_size", 0, "chunk_size: must be > 0 bytes"),
    ("chunk_interval", 0.0, "chunk_interval: must be > 0 s"),
    ("chunk_interval", float("nan"), "chunk_interval: must be > 0 s"),
    ("compression", "gzip", "compression: must be zstd, lz4 or none"),
    ("discovery_period", 0.0, "discovery_period: must be > 0 s"),
    ("settle_time", -1.0, "settle_time: must be >= 0 s"),
])
def test_bad_values_name_the_parameter(name, value, message):
    with pytest.raises(ValueError, match=message):
        RecorderSettings.from_parameters(raw(output="o.mcap", **{name: value}))


def test_default_output_path_never_overwrites(tmp_path):
    now = datetime(2026, 1, 2, 3, 4, 5)
    first = default_output_path(now, tmp_path)
    assert first == tmp_path / "20260102-030405.mcap"
    first.write_bytes(b"")
    second = default_output_path(now, tmp_path)
    assert second == tmp_path / "20260102-030405-1.mcap"
    second.write_bytes(b"")
    assert default_output_path(now, tmp_path) == tmp_path / "20260102-030405-2.mcap"
    empty = RecorderSettings.from_parameters(raw())
    assert empty.output.parent == Path("runs") and empty.output.suffix == ".mcap"
