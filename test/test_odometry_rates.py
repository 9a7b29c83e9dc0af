# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Guidance on odometry streams of any rate (core/experiments/odometry_rates.py)."""
import numpy as np
import pytest

from quad_mpc_ros.core.errors import ValidationError
from quad_mpc_ros.core.experiments.odometry_rates import StreamSpec, fly_stream


def test_stamps_jitter_dropout_and_gap():
    clean = StreamSpec(rate=50.0, duration=10.0).stamps()
    np.testing.assert_allclose(np.diff(clean), 0.02, atol=1e-12)
    jit = np.diff(StreamSpec(rate=50.0, duration=10.0, jitter=0.5).stamps())
    assert jit.min() >= 0.01 - 1e-12 and jit.max() <= 0.03 + 1e-12 and jit.std() > 0.003
    lost = StreamSpec(rate=50.0, duration=10.0, dropout=0.1).stamps()
    assert 0.8 * len(clean) < len(lost) < 0.97 * len(clean)
    gap = StreamSpec(rate=50.0, duration=10.0, gap=0.5, gap_at=4.0).stamps()
    assert np.diff(gap).max() == pytest.approx(0.52, abs=0.021)
    with pytest.raises(ValidationError):
        StreamSpec(jitter=1.5)


@pytest.mark.parametrize("rate", [50.0, 250.0])
def test_offset_free_at_high_rates_finds_the_wind_and_the_setpoint(rate):
    """With the estimator on measured intervals a 50 or 250 Hz stream gives the same result
    as the 1/dt stream: d̂ within 5 % of the wind force, the setpoint held (before, 50 Hz
    odometry left d̂ at a fifth of the force and the vehicle 0.3 m off in an independent
    simulator)."""
    wind = (1.0, -0.5, 0.0)
    f = fly_stream(StreamSpec(rate=rate, duration=12.0, wind=wind))
    ref = fly_stream(StreamSpec(rate=10.0, duration=12.0, wind=wind))
    assert np.linalg.norm(np.subtract(f.disturbance, wind)) < 0.05 * np.linalg.norm(wind)
    assert f.final_error < 0.01 and ref.final_error < 0.01
    assert f.max_tilt <= 1.1 * ref.max_tilt


def test_imperfect_stream_keeps_the_result():
    """+-50 % jitter, 10 % drop-out and a 0.5 s gap: final error within 1 cm of the clean
    run, no tilt spike above its maximum + 2 degrees, and every imperfection counted."""
    base = StreamSpec(rate=50.0, duration=12.0, wind=(1.0, 0.0, 0.0))
    clean = fly_stream(base)
    bad = fly_stream(StreamSpec(rate=50.0, duration=12.0, wind=(1.0, 0.0, 0.0), jitter=0.5,
                                dropout=0.1, gap=0.5, gap_at=6.0, seed=3))
    assert abs(bad.final_error - clean.final_error) < 0.01
    assert bad.max_tilt < clean.max_tilt + np.radians(2.0)
    assert bad.counts["odom_gaps"] == 1 and bad.counts["odom_missing"] > 0
    assert bad.counts["odom_jitter"] > 0


def test_latency_compensation_over_the_commands_sent_holds_a_late_loop():
    """Commands taking effect 100 ms after their odometry (5 periods at 50 Hz) on the
    Hummingbird's model: without compensation the step is lost; with it (predicting over the
    commands already sent, the estimator flown on the inputs in force) it flies as on time."""
    from quad_mpc_ros.core.control.control_loop import LatencyOptions
    from quad_mpc_ros.core.model.vehicle import resolve_vehicle

    params = resolve_vehicle("hummingbird").params()
    on_time = fly_stream(StreamSpec(rate=50.0, duration=12.0), params=params)
    late = StreamSpec(rate=50.0, duration=12.0, latency=0.1)
    off = fly_stream(late, params=params)
    on = fly_stream(late, params=params, latency=LatencyOptions(enabled=True, max_age=0.2))
    assert off.final_error > 0.1 or off.max_tilt > on_time.max_tilt + np.radians(20.0)
    assert on.final_error < 1e-3 and on.max_tilt < on_time.max_tilt + np.radians(1.0)
