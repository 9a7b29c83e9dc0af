# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Per-message CPU of the core part of ``mpc_node``'s odometry callback, in process (µs).

What the node runs per odometry message once the bytes are decoded, on the guidance the node
builds (offset-free MPC, holding its start pose, default odometry limits and stream options),
for a hovering vehicle with small noise, stamped like a 250 Hz wall-clock stream (4 ms ± a
jitter of up to 0.3 ms, so every measured interval differs, as on a real clock):

- ``odometry_to_state``: ``frames.odometry_to_state`` (pose and body twist -> state);
- ``guidance_step``: ``GuidanceLoop.step`` (range checks, stamp classification, target,
  estimator update over the measured interval, the MPC step);
- ``callback_core``: the two together, the work per message;
- ``*_cold``: the same with about 8 MB of other memory touched between messages, so the code's
  data is out of the caches each time;
- ``*_idle``: the same with the thread asleep for one period (4 ms) before each message, as the
  node between two odometry messages. On the shared 2-core VM of docs/results.md this is what
  the node pays: the thread wakes on a CPU that ran something else meanwhile (other processes,
  other guests), and the same code costs several times its warm figure.

Run: ``python bench/bench_guidance_step.py [--messages 2000]``; prints one JSON line (p50 and
mean µs per part). Side by side with other code: run the same file with that checkout's Python
(``cd /work/main && .venv/bin/python /path/to/bench/bench_guidance_step.py``): the package
imported is that environment's.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as bring-up runs the node

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import stats_us

PERIOD_NS = 4_000_000  # 250 Hz
JITTER_NS = 300_000  # +- uniform


def _messages(count: int, seed: int = 3) -> list[tuple[list[float], ...]]:
    """``count`` (position, quaternion, v_body, omega_body, stamp) of a noisy hover at 1 m."""
    from quad_mpc_ros.core.model import frames

    rng = np.random.default_rng(seed)
    out = []
    stamp = 10**9
    for _ in range(count):
        x = np.zeros(12)
        x[2] = 1.0
        x += rng.normal(0.0, [0.01] * 3 + [0.005] * 3 + [0.02] * 3 + [0.01] * 3)
        p, q, v, w = frames.state_to_odometry(x)
        stamp += PERIOD_NS + int(rng.integers(-JITTER_NS, JITTER_NS + 1))
        out.append((p.tolist(), q.tolist(), v.tolist(), w.tolist(), [stamp]))
    return out


def _loop():
    """The guidance ``mpc_node`` builds with its defaults and offset_free true."""
    from quad_mpc_ros.core.control.control_loop import GuidanceLoop
    from quad_mpc_ros.core.control.mpc import MPC, MpcOptions
    from quad_mpc_ros.core.control.trajectory import GuidanceTarget
    from quad_mpc_ros.core.model.params import QuadParams

    params = QuadParams()
    mpc = MPC(params, options=MpcOptions(offset_free=True))
    mpc.prepare()
    return GuidanceLoop(mpc, GuidanceTarget(2.0, params.dt, params.horizon))


#: The passes over the messages, by the suffix of their figures: back to back (warm), with
#: 8 MB of other memory touched before each message (cold), and with the thread asleep for
#: one 250 Hz period before each (idle, as the node between two odometry messages).
PASSES = ("", "_cold", "_idle")


def run(messages: int) -> dict:
    """Timings (µs) per message of each part, in each of :data:`PASSES` (module doc)."""
    from quad_mpc_ros.core.model import frames

    msgs = _messages(messages)
    junk = np.ones(1 << 20)  # 8 MB: touched between messages to evict the caches
    times: dict[str, list[float]] = {part + sfx: [] for sfx in PASSES for part in (
        "odometry_to_state", "guidance_step", "callback_core")}
    clock = time.thread_time  # CPU time of this thread, as the node's CPU figure
    for sfx in PASSES:
        loop = _loop()
        for p, q, v, w, (stamp,) in msgs:
            if sfx == "_cold":
                junk += 1.0
            elif sfx == "_idle":
                time.sleep(PERIOD_NS * 1e-9)
            t0 = clock()
            x = frames.odometry_to_state(p, q, v, w)
            t1 = clock()
            loop.step(x, v, w, stamp)
            t2 = clock()
            times["odometry_to_state" + sfx].append(t1 - t0)
            times["guidance_step" + sfx].append(t2 - t1)
            times["callback_core" + sfx].append(t2 - t0)
    skip = min(200, messages // 5)  # the first steps build the solver's and filter's models
    out = {}
    for k, ts in times.items():
        s = stats_us(ts[skip:])
        out[k] = {"p50_us": round(s["p50_us"], 1), "mean_us": round(s["mean_us"], 1)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=2000)
    args = ap.parse_args(argv)
    print(json.dumps({"messages": args.messages, **run(args.messages)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
