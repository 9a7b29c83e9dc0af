# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""When an odometry stream's samples are taken and which ones are lost (docs/maths.md §11.4).

The one source of truth for imperfect odometry streams: ``plant_node`` in ``realtime`` mode
(parameters ``odom_rate``, ``odom_jitter``, ``odom_dropout``, ``odom_outage``, ``odom_seed``) and
the in-process flights of core.experiments.odometry_rates (``StreamSpec.stamps``) draw their
samples from :class:`SampleSchedule`; :class:`SampleClock` puts a schedule on a node's clock.

Sample 0 is taken at t = 0 and always published. Sample i >= 1 follows sample i - 1 after
``h_i = (1 + e_i) / rate`` with e_i uniform in [-jitter, jitter]: jitter is irregular
*sampling* (the stamp is the sample's true time), not a wrong stamp. It is lost (taken, not
published: the vehicle flies on) when a uniform draw in [0, 1) is below ``dropout``, or when its
schedule time lies strictly inside the gap (``gap_at``, ``gap_at + gap``). The draws come from
one numpy Generator seeded by ``seed``, in blocks of ``block`` samples: ``block`` jitter draws,
then ``block`` loss draws (sample i uses jitter draw i - 1 and loss draw i).

``latency`` (s) holds each published sample back by :attr:`SamplingSpec.delay_samples` =
round(latency · rate) periods (:class:`DelayLine`): it keeps the stamp of its sample time and
is sent with the first sample taken at least (delay_samples - 1/2) periods after it (at a
steady rate, the one taken that many periods later), so a receiver reads it that much late
(the latency rounded to whole periods): a vehicle's transport and estimator delay, known, for
testing latency compensation.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from ..errors import ValidationError
from ..infra.validation import finite_float, integer

#: Largest relative jitter and loss probability (a stream of intervals near zero, or of lost
#: messages only, is not a stream).
MAX_JITTER = 0.9
MAX_DROPOUT = 0.9
#: Samples drawn per refill of a long-running schedule (the node's).
DEFAULT_BLOCK = 1024

T = TypeVar("T")


@dataclass(frozen=True)
class SamplingSpec:
    """A sampling schedule: ``rate`` (Hz, > 0), ``jitter`` (relative, [0, 0.9]: intervals
    uniform in [1 - jitter, 1 + jitter] / rate), ``dropout`` (probability a sample is lost,
    [0, 0.9]), ``gap`` (s without published samples, 0 = none) starting at ``gap_at`` (s of
    schedule time), ``seed`` (int), ``latency`` (s >= 0 each published sample is held back:
    :class:`DelayLine`, :attr:`delay_samples`). Raises ValidationError on a bad value."""

    rate: float
    jitter: float = 0.0
    dropout: float = 0.0
    gap: float = 0.0
    gap_at: float = 0.0
    seed: int = 0
    latency: float = 0.0

    def __post_init__(self) -> None:
        finite_float(self.rate, "rate", strictly_positive=True)
        for name, top in (("jitter", MAX_JITTER), ("dropout", MAX_DROPOUT)):
            value = finite_float(getattr(self, name), name)
            if not 0.0 <= value <= top:
                raise ValidationError(f"{name} must be in [0, {top}], got {value}")
        finite_float(self.gap, "gap", minimum=0.0)
        finite_float(self.gap_at, "gap_at", minimum=0.0)
        integer(self.seed, "seed", 0)
        finite_float(self.latency, "latency", minimum=0.0)

    @property
    def period(self) -> float:
        """Nominal interval 1 / rate (s)."""
        return 1.0 / self.rate

    @property
    def delay_samples(self) -> int:
        """Samples each published one is held back: round(latency · rate)."""
        return round(self.latency * self.rate)


class SampleSchedule:
    """The samples after sample 0 of ``spec``, one per :meth:`next` (module docstring).

    ``block``: samples drawn per refill (> 0); the sequence depends on it only through the
    order of the draws (a schedule is reproducible for a given spec and block).
    """

    def __init__(self, spec: SamplingSpec, block: int = DEFAULT_BLOCK) -> None:
        self.spec = spec
        self._block = integer(block, "block", 1)
        self._rng = np.random.default_rng(spec.seed)
        self._intervals = np.empty(0)
        self._loss = np.empty(0)
        self.index = 0  # of the last sample returned (0: only sample 0 so far)
        self.time = 0.0  # its schedule time (s)

    def _refill(self) -> None:
        """Draw one more block: the jitter draws first, then the loss draws."""
        s = self.spec
        h = 1.0 / s.rate
        more = h * (1.0 + self._rng.uniform(-s.jitter, s.jitter, self._block))
        self._intervals = np.concatenate([self._intervals, more])
        self._loss = np.concatenate([self._loss, self._rng.uniform(size=self._block)])

    def next(self) -> tuple[float, bool]:
        """Advance to the next sample: (interval since the previous sample (s), published).
        Updates :attr:`index` and :attr:`time` (the sample's schedule time, s)."""
        i = self.index + 1
        while i >= len(self._loss):
            self._refill()
        h = float(self._intervals[i - 1])
        self.index, self.time = i, self.time + h
        s = self.spec
        in_gap = s.gap > 0.0 and s.gap_at < self.time < s.gap_at + s.gap
        return h, bool(self._loss[i] >= s.dropout) and not in_gap


def schedule_times(spec: SamplingSpec, duration: float, block: int = DEFAULT_BLOCK) -> np.ndarray:
    """The published samples' schedule times (s, increasing, first 0) up to ``duration`` (s).
    Raises ValidationError on a bad duration."""
    finite_float(duration, "duration", strictly_positive=True)
    schedule, times = SampleSchedule(spec, block), [0.0]
    while True:
        _, published = schedule.next()
        if schedule.time > duration:
            return np.array(times)
        if published:
            times.append(schedule.time)


class SampleClock:
    """When the samples of ``spec`` fall on a clock that started at ``start_ns`` (ns), and the
    intervals between the samples actually taken: the re-armed sample timer of ``plant_node``
    and of tools/rotorpy_driver.py, in pure form.

    :meth:`arm` draws the next sample and says how long to wait for its schedule time;
    :meth:`take` measures the span since the plant was last integrated to: the previous sample,
    or a command's arrival. A realtime plant integrates up to each arrival with the command in
    force before taking the new one, so a command acts from when it arrived, as on a vehicle,
    not from the sample before it (which would hide part of the loop's latency).
    """

    def __init__(self, spec: SamplingSpec, start_ns: int) -> None:
        self.schedule = SampleSchedule(spec)
        self.t0_ns = self.last_ns = int(start_ns)
        self.published = True  # of the sample armed last (sample 0: always)

    def arm(self, now_ns: int) -> int:
        """Draw the next sample (:attr:`published` says if it is published); ns (>= 1) from
        ``now_ns`` to its schedule time. A sample already due is taken at once and the
        schedule's clock moves on to now: a stall is never caught up by a burst."""
        _, self.published = self.schedule.next()
        wait = self.t0_ns + round(self.schedule.time * 1e9) - int(now_ns)
        if wait < 0:
            self.t0_ns -= wait
        return max(1, wait)

    def elapsed(self, now_ns: int) -> float:
        """Seconds from the last :meth:`take` (or the start) to ``now_ns``, without taking."""
        return (int(now_ns) - self.last_ns) * 1e-9

    def take(self, now_ns: int) -> float:
        """Seconds since the previous take (a sample, or a command's arrival), which
        ``now_ns`` becomes; 0 (and nothing taken) for a clock that did not move forward."""
        interval = self.elapsed(now_ns)
        if interval <= 0.0:
            return 0.0
        self.last_ns = int(now_ns)
        return interval


class DelayLine(Generic[T]):
    """Samples held back by ``samples`` sample periods of ``period`` s, by their stamps: a
    sample pushed at t leaves with the first push at or after t + (samples - 1/2) · period.
    At a steady rate that is the push of the sample taken ``samples`` periods later (the
    latency rounded to whole periods, the timer's wake-up jitter not mattering); after a
    stall, whose late wake-ups may come in a burst, nothing leaves younger than that. Lost
    samples hold nothing. ``samples`` 0: at once. Raises ValidationError for a negative count
    or a period that is not finite and positive."""

    def __init__(self, samples: int, period: float) -> None:
        self.samples = integer(samples, "samples", 0)
        period = finite_float(period, "period", strictly_positive=True)
        self._hold_ns = round((self.samples - 0.5) * period * 1e9) if self.samples else 0
        self._queue: deque[tuple[int, T]] = deque()

    @classmethod
    def of(cls, spec: SamplingSpec | None) -> DelayLine[T]:
        """The line of ``spec``'s latency (:attr:`SamplingSpec.delay_samples` periods); no
        schedule (None): at once."""
        return cls(0, 1.0) if spec is None else cls(spec.delay_samples, spec.period)

    def push(self, sample: T | None, stamp_ns: int) -> list[T]:
        """Take ``sample`` stamped ``stamp_ns`` (ns, the sample's time and now; None: a lost
        one, nothing held); the samples now due, oldest first (none yet: empty)."""
        if sample is not None:
            self._queue.append((int(stamp_ns), sample))
        due = []
        while self._queue and stamp_ns - self._queue[0][0] >= self._hold_ns:
            due.append(self._queue.popleft()[1])
        return due

    def clear(self) -> None:
        """Drop what is held (a new episode: the old one's samples are never sent)."""
        self._queue.clear()

    def __len__(self) -> int:
        return len(self._queue)
