# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The tuner's monitoring messages: ``fala/episode`` and ``fala/probabilities`` (std_msgs only).

``fala/episode``: Float64MultiArray, 1-D, one per iteration, the fields named (comma-separated)
in ``layout.dim[0].label``: :data:`EPISODE_FIELDS` (the last three: the safety envelope's
abort of this episode, 0 or 1, the run's aborts so far, and the aborted episode's worst excess
over the envelope until recovered, 0.1 = 10 %), then the 16 sampled weights q_x..q_psid,
r_u1..r_u4. ``fala/probabilities``: Float64MultiArray (16, 10), dims ``automaton`` and
``action``, the action probabilities after the update.
"""
from __future__ import annotations

import array
import math
from collections.abc import Sequence

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ..core.tuning.loop import IterationInfo

#: the fields of episode_values, then the tuner's abort fields (aborted: 1 if this iteration's
#: episode was aborted by the safety envelope; aborts: the run's aborted episodes so far;
#: abort_excess: the aborted episode's worst relative excess over the envelope, recovery
#: included, 0.1 = 10 %, 0 if not aborted)
VALUE_FIELDS = ["iteration", "cost", "rc", "reward", "min_max_prob", "j_min", "j_mean", "best_cost"]
EPISODE_FIELDS = VALUE_FIELDS + ["aborted", "aborts", "abort_excess"]


def episode_values(info: IterationInfo) -> tuple[list[float], np.ndarray, np.ndarray]:
    """(VALUE_FIELDS values, q (12,), r (4,)) of a core.tuning IterationInfo."""
    step, fala = info.step, info.fala
    q, r = fala.weights_for(step.indices)
    best = fala.best
    values = [step.iteration, step.cost, step.rc, step.reward, fala.min_max_probability,
              step.j_min, step.j_mean, best[2] if best is not None else math.nan]
    return [float(v) for v in values], np.asarray(q, float), np.asarray(r, float)


def episode_message(values: Sequence[float], q: np.ndarray, r: np.ndarray,
                    weight_names: Sequence[str]) -> Float64MultiArray:
    """The ``fala/episode`` message of one iteration (module docstring)."""
    msg = Float64MultiArray()
    labels = ",".join(list(EPISODE_FIELDS) + list(weight_names))
    n = len(values) + len(q) + len(r)
    msg.layout.dim = [MultiArrayDimension(label=labels, size=n, stride=n)]
    msg.data = array.array("d", list(values) + q.tolist() + r.tolist())
    return msg


def probabilities_message(p: np.ndarray) -> Float64MultiArray:
    """The ``fala/probabilities`` message of an (automata, actions) probability array."""
    msg = Float64MultiArray()
    na, nb = p.shape
    msg.layout.dim = [
        MultiArrayDimension(label="automaton", size=na, stride=na * nb),
        MultiArrayDimension(label="action", size=nb, stride=nb),
    ]
    data = array.array("d")
    data.frombytes(np.ascontiguousarray(p, dtype=float).tobytes())
    msg.data = data
    return msg
