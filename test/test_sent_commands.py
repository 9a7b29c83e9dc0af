# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""core.control.sent_commands: the inputs a vehicle flew while its odometry aged."""
import numpy as np
import pytest

from quad_mpc_ros.core.control.sent_commands import SentCommands

MS = 1_000_000


def _u(k: float) -> np.ndarray:
    return np.array([k, 0.0, 0.0, 0.0])


@pytest.fixture
def sent() -> SentCommands:
    s = SentCommands()
    for t, k in ((10, 1.0), (30, 2.0), (50, 3.0)):  # commands 1, 2, 3 in force from 10, 30, 50 ms
        s.record(t * MS, _u(k))
    return s


def test_segments_start_with_the_command_in_force_and_switch_at_each_effect_time(sent):
    parts = sent.segments(20 * MS, 60 * MS, _u(0.0))
    assert [round(d * 1e3, 9) for d, _ in parts] == [10.0, 20.0, 10.0]
    assert [u[0] for _, u in parts] == [1.0, 2.0, 3.0]
    assert sum(d for d, _ in parts) == pytest.approx(0.04)
    # at an effect time exactly: that command is in force
    assert [u[0] for _, u in sent.segments(30 * MS, 40 * MS, _u(0.0))] == [2.0]


def test_before_everything_recorded_the_given_command_holds(sent):
    parts = sent.segments(0, 15 * MS, _u(9.0))
    assert [(round(d * 1e3, 9), u[0]) for d, u in parts] == [(10.0, 9.0), (5.0, 1.0)]
    assert sent.segments(5 * MS, 5 * MS, _u(9.0)) == []


def test_average_is_the_time_weighted_input(sent):
    np.testing.assert_allclose(sent.average(20 * MS, 60 * MS, _u(0.0)), _u((10 + 40 + 30) / 40))
    np.testing.assert_allclose(sent.average(5 * MS, 5 * MS, _u(7.0)), _u(7.0))


def test_a_clock_going_back_starts_the_record_again(sent):
    sent.record(5 * MS, _u(4.0))
    assert len(sent) == 1
    assert [u[0] for _, u in sent.segments(10 * MS, 20 * MS, _u(0.0))] == [4.0]
    sent.clear()
    assert len(sent) == 0


def test_the_record_is_bounded():
    s = SentCommands(maxlen=3)
    for k in range(10):
        s.record(k * MS, _u(float(k)))
    assert len(s) == 3
