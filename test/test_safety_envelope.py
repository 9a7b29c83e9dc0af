# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""core.experiments.safety_envelope: the predictive envelope check against analytic cases."""
from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mpc_ros.core.errors import ValidationError
from quad_mpc_ros.core.experiments.episode_protocol import (
    ABORTED, EPISODE, READY, RECOVERED, FlyBackEpisode, SettleTolerance,
)
from quad_mpc_ros.core.experiments.safety_envelope import (
    EnvelopeWatch, Lookahead, SafetyEnvelope, predict_state,
)

DT = 0.1
NS = 1_000_000_000


def state(p=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), tilt=0.0, tilt_rate=0.0, rate=0.0):
    x = np.zeros(12)
    x[0:3], x[6:9], x[3], x[9], x[11] = p, v, tilt, tilt_rate, rate
    return x


def first_abort(watch, samples, dt=DT):
    """Index of the first sample the watch aborts on (None: none)."""
    for k, x in enumerate(samples):
        if watch.check(round(k * dt * NS), x) is not None:
            return k
    return None


def test_predict_state_is_exact_for_constant_rates_and_accelerations():
    t, a, w_dot = 0.37, np.array([1.0, -2.0, 0.5]), 3.0
    prev = state(p=(1, 2, 3), v=(0.5, 0.0, -1.0), tilt=0.1, tilt_rate=0.2, rate=1.0)
    x = state(p=(1, 2, 3), v=prev[6:9] + a * DT, tilt=0.1, tilt_rate=0.2, rate=1.0 + w_dot * DT)
    got = predict_state(x, t, prev, DT)
    np.testing.assert_allclose(got[0:3], x[0:3] + x[6:9] * t)  # p + v t
    np.testing.assert_allclose(got[6:9], x[6:9] + a * t)  # v + a t (a from the two states)
    assert got[3] == pytest.approx(0.1 + 0.2 * t) and got[11] == pytest.approx(x[11] + w_dot * t)
    np.testing.assert_allclose(predict_state(x, t)[6:12], x[6:12])  # no previous: rates held
    short = predict_state(x, t, prev, DT, attitude_horizon=0.1)
    np.testing.assert_allclose(short[0:3], got[0:3])
    assert short[3] == pytest.approx(0.1 + 0.2 * 0.1) and short[11] == pytest.approx(x[11] + w_dot * 0.1)


@pytest.mark.parametrize("horizon", [0.0, 0.25, 0.5])
def test_a_constant_velocity_approach_aborts_exactly_when_x_plus_v_t_crosses(horizon):
    env, v = SafetyEnvelope(geofence_min=(-10, -10, -10), geofence_max=(10, 10, 10)), 2.3
    samples = [state(p=(v * k * DT, 0, 0), v=(v, 0, 0)) for k in range(80)]
    k = first_abort(EnvelopeWatch(env, Lookahead(horizon)), samples)
    # the first k with x + v t > 10
    assert k == next(i for i in range(80) if v * i * DT + v * horizon > 10)
    assert v * k * DT <= 10 + 1e-9 or horizon == 0.0  # aborted before the fence


def test_no_abort_when_moving_away_or_braking_inside_the_envelope():
    env = SafetyEnvelope(geofence_min=(-10, -10, -10), geofence_max=(10, 10, 10), max_speed=4.0,
                         max_tilt=0.5)
    watch = EnvelopeWatch(env, Lookahead(1.0))
    away = [state(p=(9.9 - 2 * k * DT, 0, 0), v=(-2, 0, 0)) for k in range(20)]
    assert first_abort(watch, away) is None  # next to the fence, leaving it
    braking = [state(v=(3.9 - 3 * k * DT, 0, 0)) for k in range(10)]  # 3.9 m/s, -3 m/s^2
    assert first_abort(EnvelopeWatch(env, Lookahead(1.0)), braking) is None
    tilting_back = [state(tilt=0.49 - 0.5 * k * DT, tilt_rate=-0.5) for k in range(10)]
    assert first_abort(EnvelopeWatch(env, Lookahead(1.0)), tilting_back) is None


def test_speed_tilt_and_rate_abort_when_their_prediction_crosses():
    env = SafetyEnvelope(max_speed=4.0, max_tilt=0.6, max_rate=2.0)
    t, a = 0.3, 4.7  # look-ahead s, acceleration m/s^2
    speed = [state(v=(0, a * k * DT, 0)) for k in range(20)]
    k = first_abort(EnvelopeWatch(env, Lookahead(t)), speed)
    # from the second sample the acceleration is known: a k dt + a t > 4
    assert k == next(i for i in range(1, 20) if a * i * DT + a * t > 4)
    # the attitude is predicted to the next check only: one measured interval (DT) ahead
    tilt = [state(tilt=0.23 * k * DT, tilt_rate=0.23) for k in range(40)]
    k = first_abort(EnvelopeWatch(env, Lookahead(t)), tilt)
    assert k == next(i for i in range(1, 40) if 0.23 * i * DT + 0.23 * DT > 0.6)
    rate = [state(rate=-1.7 * k * DT) for k in range(20)]  # |yaw rate| growing at 1.7 rad/s^2
    k = first_abort(EnvelopeWatch(env, Lookahead(t)), rate)
    assert k == next(i for i in range(1, 20) if 1.7 * i * DT + 1.7 * DT > 2)


def test_auto_lookahead_is_the_largest_recent_interval_plus_the_latency():
    watch = EnvelopeWatch(SafetyEnvelope(), Lookahead(None, latency=0.3))
    assert watch.horizon() == pytest.approx(0.3)  # nothing measured yet
    stamps = [0.0, 0.1, 0.2, 0.45, 0.55, 0.65]
    for s in stamps:
        watch.observe(round(s * NS), state())
    assert watch.horizon() == pytest.approx(0.25 + 0.3)
    assert watch.lookahead.attitude_horizon(watch._intervals) == pytest.approx(0.25)
    assert Lookahead(0.2).attitude_horizon([0.25]) == 0.2 and Lookahead(0.5).attitude_horizon([0.1]) == 0.1
    for k in range(1, 25):  # the late interval leaves the window
        watch.observe(round((0.65 + 0.1 * k) * NS), state())
    assert watch.horizon() == pytest.approx(0.1 + 0.3)
    with pytest.raises(ValidationError):
        Lookahead(-0.1)
    with pytest.raises(ValidationError):
        Lookahead(None, latency=math.nan)


def test_bunched_realtime_ticks_do_not_inflate_the_acceleration():
    # each message advanced one period at 1 m/s^2; one pair arrives 5 ms apart (a late tick)
    env = SafetyEnvelope(max_speed=4.0)
    watch = EnvelopeWatch(env, Lookahead(0.5))
    stamps = [0.0, 0.1, 0.2, 0.3, 0.395, 0.4, 0.5]
    samples = [state(v=(2.0 + 1.0 * k * DT, 0, 0)) for k in range(len(stamps))]
    # over the 5 ms stamp difference the acceleration would look like 20 m/s^2 (predicted 12 m/s)
    assert all(watch.check(round(s * NS), x) is None for s, x in zip(stamps, samples, strict=True))


def braked_flight(lookahead, delay=0.2, accel=5.0, vmax=4.0, steps=80):
    """A vehicle accelerating at ``accel`` until the envelope aborts, then still accelerating
    for ``delay`` s (the abort reaching the vehicle) before braking at ``accel``; returns
    (episode, the worst speed excess of the flight)."""
    env = SafetyEnvelope(max_speed=vmax)
    ep = FlyBackEpisode(steps, np.zeros(3), np.array([20.0, 0, 0]), SettleTolerance(settle_time=0.0), env,
                        lookahead=Lookahead(lookahead))
    ep.feed(0, state())
    ep.begin()
    p = v = 0.0
    abort_at, worst = None, 0.0
    for k in range(1, 400):
        t = k * DT
        ep.feed(round(t * NS), state(p=(p, 0, 0), v=(v, 0, 0)))
        worst = max(worst, v / vmax - 1.0)
        if ep.phase == ABORTED and abort_at is None:
            abort_at = t
        a = accel if abort_at is None or t < abort_at + delay - 1e-9 else -accel * np.sign(v)
        v, p = v + a * DT, p + v * DT + 0.5 * a * DT ** 2
    return ep, worst


def test_a_lookahead_covering_the_latency_keeps_the_overshoot_inside_10_percent():
    late, worst_late = braked_flight(0.0)  # the measured state only: one period late + the delay
    assert late.reason is not None and worst_late > 0.1
    assert late.worst_excess() == pytest.approx(worst_late)
    early, worst_early = braked_flight(DT + 0.2)  # an interval + the delay
    assert early.reason.startswith("predicted") and worst_early <= 0.1
    assert early.worst_excess() == pytest.approx(worst_early)
    assert early.abort_excess() == 0.0  # aborted on the prediction, still inside


def test_recovery_is_tracked_until_settled_at_the_start():
    env = SafetyEnvelope(max_speed=1.0)
    ep = FlyBackEpisode(50, np.zeros(3), np.ones(3), SettleTolerance(0.1, 0.1, settle_time=0.3), env,
                        lookahead=Lookahead(0.0))
    assert [ep.feed(k * NS // 10, state()) for k in range(4)][-1] == READY  # 0.3 s settled
    ep.begin()
    assert ep.feed(4 * NS // 10, state()) == EPISODE
    assert ep.feed(5 * NS // 10, state(p=(0.1, 0, 0), v=(1.05, 0, 0))) == ABORTED
    recovery = [state(p=(0.2, 0, 0), v=(1.2, 0, 0)), state(p=(0.3, 0, 0), v=(0.5, 0, 0))]
    recovery += [state()] * 4
    phases = [ep.feed((6 + k) * NS // 10, x) for k, x in enumerate(recovery)]
    assert phases[:5] == [ABORTED] * 5 and phases[5] == RECOVERED  # 0.3 s at the start at rest
    assert ep.abort_excess() == pytest.approx(0.05) and ep.worst_excess() == pytest.approx(0.2)
    ep.feed(20 * NS, state(v=(3.0, 0, 0)))  # after the recovery: no longer the episode's
    assert ep.worst_excess() == pytest.approx(0.2)
    assert ep.cost() == ep.bounds.penalty(50)


class _Parameters:
    """NodeParameters' declare() over a dict of overrides (tuner_protocol.declare uses only it)."""

    def __init__(self, **overrides):
        self.overrides = overrides

    def declare(self, name, default, description="", read_only=True):
        return self.overrides.get(name, default)


def test_tuner_parameters_give_the_lookahead():
    from quad_mpc_ros.core.errors import ConfigError
    from quad_mpc_ros.core.experiments.safety_envelope import DEFAULT_LATENCY
    from quad_mpc_ros.nodes import tuner_protocol

    protocol, _ = tuner_protocol.declare(_Parameters())
    assert protocol.lookahead == Lookahead(None, DEFAULT_LATENCY)  # auto
    protocol, _ = tuner_protocol.declare(_Parameters(envelope_lookahead=0.5, envelope_latency=0.0))
    assert protocol.lookahead == Lookahead(0.5, 0.0)
    assert protocol.fly_back(3, np.zeros(3)).lookahead == Lookahead(0.5, 0.0)
    with pytest.raises(ConfigError, match="envelope_latency"):
        tuner_protocol.declare(_Parameters(envelope_latency=-1.0))
