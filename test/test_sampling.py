# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Odometry sampling schedules (core/model/sampling.py): intervals, losses, gap, seeds."""
import numpy as np
import pytest

from quad_mpc_ros.core.errors import ValidationError
from quad_mpc_ros.core.model.sampling import (DelayLine, SampleClock, SampleSchedule, SamplingSpec,
                                              schedule_times)


def _draw(spec: SamplingSpec, n: int, block: int = 1024) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(intervals, published, schedule times) of the first n samples after sample 0."""
    sched = SampleSchedule(spec, block)
    out = [(*sched.next(), sched.time) for _ in range(n)]
    h, pub, t = zip(*out, strict=True)
    return np.array(h), np.array(pub), np.array(t)


def test_clean_schedule_is_the_nominal_rate():
    h, pub, t = _draw(SamplingSpec(50.0), 500)
    assert np.all(h == 0.02) and pub.all()
    np.testing.assert_allclose(t, 0.02 * np.arange(1, 501), rtol=1e-12)


def test_jitter_is_uniform_within_its_bounds():
    """Intervals in [(1 - j), (1 + j)] / rate with the mean and standard deviation of a
    uniform distribution (j / (rate sqrt 3)), across many refills."""
    rate, j, n = 100.0, 0.5, 20000
    h, _, _ = _draw(SamplingSpec(rate, jitter=j, seed=4), n, block=97)
    assert h.min() >= (1 - j) / rate and h.max() <= (1 + j) / rate
    # mean: standard error j / (rate sqrt(3 n)) ~ 2e-5 s, 5 of them allowed
    assert abs(h.mean() - 1 / rate) < 5 * j / (rate * np.sqrt(3 * n))
    assert h.std() == pytest.approx(j / (rate * np.sqrt(3)), rel=0.03)
    assert h.min() < 0.52 / rate and h.max() > 1.48 / rate  # the whole range is used


def test_dropout_fraction_and_no_double_counting():
    n, p = 20000, 0.1
    h, pub, _ = _draw(SamplingSpec(50.0, dropout=p, seed=7), n)
    lost = 1.0 - pub.mean()
    assert abs(lost - p) < 5 * np.sqrt(p * (1 - p) / n)  # binomial: 5 standard errors
    assert np.all(h == 0.02)  # a lost sample is still taken: the next interval is the usual one


def test_gap_removes_exactly_the_samples_inside_it():
    spec = SamplingSpec(50.0, gap=0.5, gap_at=2.0)
    _, pub, t = _draw(spec, 300)
    inside = (t > 2.0) & (t < 2.5)
    assert inside.sum() >= 23 and not pub[inside].any() and pub[~inside].all()
    times = schedule_times(spec, 6.0)
    assert np.diff(times).max() == pytest.approx(0.52, abs=0.021) and times[0] == 0.0


def test_same_seed_same_schedule_other_seed_another():
    spec = SamplingSpec(50.0, jitter=0.5, dropout=0.1, seed=11)
    a, b = _draw(spec, 3000, block=64), _draw(spec, 3000, block=64)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    c = _draw(SamplingSpec(50.0, jitter=0.5, dropout=0.1, seed=12), 3000, block=64)
    assert not np.array_equal(a[0], c[0]) and not np.array_equal(a[1], c[1])


def test_draw_order_is_the_documented_one():
    """Per block: the jitter draws, then the loss draws; sample i uses jitter draw i - 1 and
    loss draw i (checked against numpy's Generator used directly)."""
    spec, block = SamplingSpec(20.0, jitter=0.3, dropout=0.2, seed=5), 50
    rng = np.random.default_rng(5)
    jit, loss = [], []
    for _ in range(3):
        jit.append(rng.uniform(-0.3, 0.3, block))
        loss.append(rng.uniform(size=block))
    jit_all, loss_all = np.concatenate(jit), np.concatenate(loss)
    h, pub, _ = _draw(spec, 140, block)
    np.testing.assert_array_equal(h, 0.05 * (1.0 + jit_all[:140]))
    np.testing.assert_array_equal(pub, loss_all[1:141] >= 0.2)


@pytest.mark.parametrize("kwargs", [
    {"rate": 0.0}, {"rate": -1.0}, {"rate": float("nan")}, {"rate": 10.0, "jitter": 0.95},
    {"rate": 10.0, "jitter": -0.1}, {"rate": 10.0, "dropout": 1.0}, {"rate": 10.0, "gap": -1.0},
    {"rate": 10.0, "gap_at": -1.0}, {"rate": 10.0, "seed": -3}, {"rate": 10.0, "seed": 1.5},
    {"rate": 10.0, "latency": -0.1}, {"rate": 10.0, "latency": float("inf")}])
def test_bad_specs_raise(kwargs):
    with pytest.raises(ValidationError):
        SamplingSpec(**kwargs)


def test_bad_block_and_duration_raise():
    with pytest.raises(ValidationError):
        SampleSchedule(SamplingSpec(10.0), block=0)
    with pytest.raises(ValidationError):
        schedule_times(SamplingSpec(10.0), 0.0)


def test_sample_clock_follows_the_schedule_and_moves_on_after_a_stall():
    """SampleClock: waits to each sample's schedule time from the start; a late wake-up is a
    longer measured interval; a stall moves the schedule's clock on (no burst)."""
    spec = SamplingSpec(50.0, jitter=0.5, dropout=0.1, seed=4)
    start = 10_000_000_000
    clock = SampleClock(spec, start)
    times = schedule_times(spec, 5.0)  # the published samples' schedule times
    now, published = start, [0.0]
    for _ in range(99):  # the timer fires exactly when asked
        now += clock.arm(now)
        assert clock.take(now) == pytest.approx(clock.schedule.spec.period, rel=0.51)
        if clock.published:
            published.append((now - start) * 1e-9)
    n = len(published)
    np.testing.assert_allclose(published, times[:n], atol=1e-9)
    wait = clock.arm(now)
    late = now + wait + 300_000_000  # woke 0.3 s late: one long interval, measured
    assert clock.take(late) == pytest.approx((late - now) * 1e-9)
    assert clock.arm(late) == 1  # the next sample was due during the stall: at once
    nxt = clock.arm(late + 1)  # and then one period or so later, not a burst of the missed ones
    assert 0.5 * spec.period * 1e9 <= nxt <= 1.5 * spec.period * 1e9
    assert clock.take(late) == 0.0 and clock.last_ns == late  # no time: no sample taken


def test_take_at_a_command_arrival_splits_the_interval_the_plant_flies():
    """A realtime plant takes at a command's arrival too: the spans between the takes (a
    sample, an arrival, the next sample) add up to the sample interval; ``elapsed`` peeks."""
    clock = SampleClock(SamplingSpec(10.0), 0)
    wait = clock.arm(0)
    assert clock.elapsed(30_000_000) == pytest.approx(0.03)
    assert clock.take(30_000_000) == pytest.approx(0.03)  # a command arrives at 30 ms
    assert clock.elapsed(30_000_000) == 0.0
    assert clock.take(wait) == pytest.approx(wait * 1e-9 - 0.03)  # the sample at 100 ms


@pytest.mark.parametrize("rate, latency, samples", [(50.0, 0.1, 5), (10.0, 0.1, 1), (10.0, 0.0, 0),
                                                    (250.0, 0.013, 3), (30.0, 0.01, 0)])
def test_latency_is_held_in_whole_samples(rate, latency, samples):
    assert SamplingSpec(rate, latency=latency).delay_samples == samples


def test_delay_line_sends_each_sample_that_many_periods_later_and_holds_nothing_for_lost_ones():
    """At a steady 10 Hz, sample i leaves with the push of sample i + 3; a lost sample (None)
    holds nothing and never leaves; clear() forgets what is held (a new episode)."""
    line: DelayLine[int] = DelayLine(3, 0.1)
    lost = {4, 5, 9}
    sent = [line.push(None if i in lost else i, i * 100_000_000) for i in range(12)]
    assert sent[:3] == [[], [], []]  # nothing due yet
    assert sent[3:] == [[] if i - 3 in lost else [i - 3] for i in range(3, 12)]
    assert len(line) == 2  # 9 was lost: 10 and 11 are held
    line.clear()
    assert len(line) == 0 and line.push(20, 2_000_000_000) == []
    now: DelayLine[int] = DelayLine.of(None)
    assert now.push(7, 0) == [7] and now.push(None, 1) == [] and len(now) == 0
    assert DelayLine.of(SamplingSpec(50.0, latency=0.1)).samples == 5
    with pytest.raises(ValidationError):
        DelayLine(-1, 0.1)
    with pytest.raises(ValidationError):
        DelayLine(1, 0.0)


def test_delay_line_sends_nothing_younger_than_the_latency_less_half_a_period():
    """At 10 Hz with one period of latency, the wake-ups of a stall (a tick 0.3 s late, the
    next 1 ns after it: SampleClock's catch-up) release a held sample only once it is 50 ms
    old (counting pushes sent it 1 ns old: 2 ms seen in CI), and a tick a little early still
    releases it."""
    line: DelayLine[int] = DelayLine(1, 0.1)
    ticks = [0, 100, 200, 500, 500.000001, 600, 695, 800, 900]  # ms
    ages = []
    for k, t in enumerate(ticks):
        for i in line.push(k, round(t * 1e6)):
            ages.append(round(t - ticks[i], 6))
    # sample 3 (the late tick) is not sent by the catch-up tick 1 ns after it but with sample 5,
    # together with sample 4 (the catch-up's own); a tick 5 ms early still sends sample 5
    assert ages == [100, 100, 300, 100, 99.999999, 95, 105, 100]
    assert min(ages) > 50
