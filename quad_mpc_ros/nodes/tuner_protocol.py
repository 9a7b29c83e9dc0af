# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The tuner's episode-protocol parameters (docs/tuning-protocol.md): how episodes start
(``episode_reset``: teleport | fly_back), the settle tolerance, the safety envelope and its
look-ahead, the fly-back weights, checked into core.experiments.episode_protocol objects."""
from __future__ import annotations

import numpy as np

from ..core.control.weights import resolve_weights
from ..core.errors import ConfigError
from ..core.experiments.episode import PAPER_START
from ..core.experiments.episode_protocol import (
    EPISODE_RESETS,
    EpisodeProtocol,
    Lookahead,
    SafetyEnvelope,
    SettleTolerance,
)
from ..core.experiments.safety_envelope import DEFAULT_LATENCY
from .parameters import NodeParameters, as_choice, as_float, as_float_list


def declare(params: NodeParameters) -> tuple[EpisodeProtocol, tuple[np.ndarray, np.ndarray] | None]:
    """episode_reset ... envelope_latency: how episodes start (teleport | fly_back), the settle
    tolerance, the safety envelope and its look-ahead, the fly-back weights. Raises ConfigError."""
    d = params.declare
    reset = as_choice(d("episode_reset", "teleport", "teleport | fly_back"), "episode_reset",
                      EPISODE_RESETS)
    spec = str(d("safe_weights", "", "fly-back weights ('': best so far, else the MPC's)"))
    try:
        env = SafetyEnvelope(
            geofence_min=tuple(as_float_list(d("geofence_min", [-30.0, -30.0, -30.0], "m"),
                                             "geofence_min", (3,))),
            geofence_max=tuple(as_float_list(d("geofence_max", [30.0, 30.0, 30.0], "m"),
                                             "geofence_max", (3,))),
            min_altitude=as_float(d("min_altitude", -1000.0, "m (z, ENU)"), "min_altitude"),
            max_tilt=as_float(d("max_tilt", 1.0, "rad"), "max_tilt", positive=True),
            max_speed=as_float(d("max_speed", 10.0, "m/s"), "max_speed", positive=True),
            max_rate=as_float(d("max_rate", 10.0, "rad/s"), "max_rate", positive=True))
        ahead = as_float(d("envelope_lookahead", -1.0, "s checked ahead (< 0: auto, the largest "
                           "recent odometry interval + envelope_latency)"), "envelope_lookahead")
        lookahead = Lookahead(None if ahead < 0 else ahead, as_float(
            d("envelope_latency", DEFAULT_LATENCY, "s added to the interval by an auto look-ahead"),
            "envelope_latency", non_negative=True))
        tol = SettleTolerance(
            as_float(d("settle_position", 0.1, "m"), "settle_position", positive=True),
            as_float(d("settle_velocity", 0.1, "m/s"), "settle_velocity", positive=True),
            as_float(d("settle_time", 1.0, "odometry s"), "settle_time", non_negative=True))
        start = as_float_list(d("start_position", [float(v) for v in PAPER_START], "m"), "start_position",
                              (3,))
        protocol = EpisodeProtocol(reset, (float(start[0]), float(start[1]), float(start[2])), tol, env,
                                   lookahead)
        safe = None if not spec else (lambda w: (np.asarray(w.q, float), np.asarray(w.r, float)))(
            resolve_weights(spec))
    except (ValueError, OSError) as exc:
        raise ConfigError(str(exc)) from None
    return protocol, safe
