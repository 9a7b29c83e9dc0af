# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""bench/bench_realtime_rates.py: the figures of a recorded flight (no ROS: synthetic records)."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import bench_realtime_rates as bench


def test_analyse_reads_error_tilt_disturbance_rate_and_answers():
    t0 = 5_000_000_000
    stamps = [t0 - 20_000_000] + [t0 + k * 20_000_000 for k in range(101)]  # 50 Hz, one before the step
    odom = {}
    for k, s in enumerate(stamps):
        x = np.zeros(12)
        x[0] = min(1.0, 0.01 * k)
        if k == 0:
            x[3] = 0.3
        elif k == 40:
            x[3], x[4] = math.radians(3.0), math.radians(4.0)
        odom[s] = x
    odom[stamps[-1]][0:3] = [1.0, 0.003, -0.004]
    cmd = set(stamps[1:91])  # 90 of the 101 samples after the step answered
    dist = [(t0 - 1, np.zeros(3)), (stamps[-1], np.array([0.98, 0.0, 0.0]))]
    r = bench.analyse(odom, cmd, dist, t0)
    assert r["final_error_m"] == pytest.approx(0.005)
    # the sample before the step (0.3 rad roll) is not counted; tilt = acos(cos(phi) cos(theta))
    assert r["max_tilt_deg"] == pytest.approx(math.degrees(math.acos(math.cos(math.radians(3.0))
                                                                      * math.cos(math.radians(4.0)))))
    assert r["disturbance_rel_error"] == pytest.approx(0.02)
    assert r["messages"] == 101 and r["rate_hz"] == pytest.approx(50.0)
    assert r["answered"] == pytest.approx(90 / 101)
    table = bench.markdown([{"stream": bench.CASES["10"].name, **r}, {"stream": "x", **r}])
    assert table.count("\n") == 3 and "+0.0 µm" in table
