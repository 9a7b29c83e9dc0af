# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``mpc/status`` and the MPC node's ``/diagnostics``, both from one core snapshot.

:class:`StatusMessages` turns a :class:`~quad_mpc_ros.core.control.control_loop.GuidanceStatus`
(the loop's counters and latest plan) and the node's own figures (stale odometry, activity,
liveness) into the two DiagnosticArrays. The keys of ``mpc/status`` (:meth:`status_values`)
are a contract with the readers (demo, report, tests): names and order stay.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from ..core.control.control_loop import GuidanceStatus
from .diagnostics import LIVENESS_KEY, diagnostic_array


@dataclass(frozen=True)
class StatusMessages:
    """The MPC node's status messages. ``node_name``: the node's name (``/diagnostics`` entry
    ``<name>: guidance``); ``qualified_name``: its fully qualified name (``mpc/status`` entry
    ``<fqn>: mpc``); ``hardware_id``: both entries' hardware_id."""

    node_name: str
    qualified_name: str
    hardware_id: str

    @staticmethod
    def status_values(s: GuidanceStatus, stamp: Time | None, message: str, stale: bool,
                      odom_age: float) -> dict[str, Any]:
        """The key/values of ``mpc/status``: the snapshot ``s`` (``message`` stands in for the
        solver status without a plan), ``stale`` odometry and its age ``odom_age`` (wall s)."""
        return {
            "stamp": f"{stamp.sec}.{stamp.nanosec:09d}" if stamp is not None else "",
            "status": s.plan_status if s.plan_status is not None else message,
            "method": s.method,
            "iterations": s.iterations,
            "solve_time": s.solve_time,
            "stage_cost": s.stage_cost,
            "cost": s.cost,
            "solves": s.solves,
            "fallback_count": s.fallback_count,
            "invalid_odom_count": s.invalid_odom_count,
            "rejected_setpoints": s.rejected_setpoints,
            "trajectories": s.trajectories,
            "rejected_trajectories": s.rejected_trajectories,
            "offset_free": s.offset_free,
            "disturbance": list(s.disturbance),
            "stale": stale,
            "odom_age": float(odom_age),
            "target": list(s.target),
            "goal": list(s.goal),
            "target_mode": s.target_mode,
            "last_problem": s.last_problem,
            **dict(s.odometry),
        }

    def status(self, s: GuidanceStatus, stamp: Time, level: bytes, message: str, stale: bool,
               odom_age: float) -> DiagnosticArray:
        """The ``mpc/status`` array stamped ``stamp`` (the odometry's, or node time when stale)."""
        return diagnostic_array(stamp, f"{self.qualified_name}: mpc", level, message,
                                self.status_values(s, stamp, message, stale, odom_age), self.hardware_id)

    @staticmethod
    def diagnostics_values(s: GuidanceStatus, active: bool, liveness_age: float) -> dict[str, Any]:
        """The key/values of the node's ``/diagnostics`` entry; ``liveness_age``: wall s since
        the node's last callback (:data:`.diagnostics.LIVENESS_KEY`)."""
        return {"active": active, "rejected_setpoints": s.rejected_setpoints, "trajectories": s.trajectories,
                "rejected_trajectories": s.rejected_trajectories, "ignored_odometry": s.ignored_odometry,
                "last_problem": s.last_problem, "solves": s.solves, "fallback_count": s.fallback_count,
                "invalid_odom_count": s.invalid_odom_count, "episodes": s.episodes,
                **dict(s.odometry), LIVENESS_KEY: float(liveness_age)}

    def diagnostics(self, s: GuidanceStatus, stamp: Time, active: bool, stale: bool,
                    liveness_age: float) -> DiagnosticArray:
        """The ``/diagnostics`` array: STALE without odometry while active, WARN with the last
        problem, else OK ('active' / 'inactive')."""
        level, message = ((DiagnosticStatus.STALE, "no odometry") if stale and active else
                          (DiagnosticStatus.WARN, s.last_problem) if s.last_problem else
                          (DiagnosticStatus.OK, "active" if active else "inactive"))
        return diagnostic_array(stamp, f"{self.node_name}: guidance", level, message,
                                self.diagnostics_values(s, active, liveness_age), self.hardware_id)


class UnsentStatus:
    """The status of a solved step that found no matched ``mpc/status`` reader, kept for the
    step's re-send. Discovery runs in each process: a reader may see itself matched with the
    writer a moment before the writer matches it, and a step answered in between, then re-sent
    (same stamp) by that client, would never get its status, since a re-sent step is not solved
    again. Published once: ``mpc/status`` is transient local, so a reader matched later still
    gets it from the writer's history."""

    def __init__(self) -> None:
        self._pending: tuple[int, tuple[Any, ...]] | None = None

    def note(self, ns: int, sent: bool, args: tuple[Any, ...]) -> None:
        """After publishing the status of step ``ns`` (stamp, ns): keep ``args`` if not ``sent``."""
        self._pending = None if sent else (ns, args)

    def take(self, ns: int) -> tuple[Any, ...] | None:
        """The kept status arguments of step ``ns`` (forgotten), or None."""
        pending, self._pending = self._pending, None
        return pending[1] if pending is not None and pending[0] == ns else None


class StreamWarnings:
    """:func:`first_stream_problems` of an odometry stream's counters (core
    ``StreamCounters``), looked for only when an imperfection was counted since the last look:
    per message that is one sum, not the counters' dict."""

    def __init__(self) -> None:
        self._seen: set[str] = set()
        self._imperfections = 0

    def new(self, counters: Any) -> list[str]:
        """The WARN texts of the kinds counted for the first time (usually none)."""
        total = sum(vars(counters).values()) - counters.messages
        if total == self._imperfections:
            return []
        self._imperfections = total
        return first_stream_problems(counters.as_dict(), self._seen)


def first_stream_problems(counts: dict[str, int], seen: set[str]) -> list[str]:
    """A WARN text for each kind of odometry-stream imperfection counted for the first time
    (``counts``: the stream's counters by name; ``seen``: the kinds reported already, updated):
    each kind is logged once, its count is in ``mpc/status`` and ``/diagnostics``."""
    texts = []
    for name, count in counts.items():
        if count and name != "odom_messages" and name not in seen:
            seen.add(name)
            texts.append(f"odometry stream: first {name[5:].replace('_', ' ')} seen "
                         "(counted in mpc/status and /diagnostics)")
    return texts
