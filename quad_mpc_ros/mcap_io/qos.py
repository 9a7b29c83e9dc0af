# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""QoS profiles as stored in rosbag2 MCAP channel metadata (``offered_qos_profiles``).

The value is a YAML list with one mapping per publisher, keys as rosbag2 writes them:
``history, depth, reliability, durability, deadline, lifespan, liveliness,
liveliness_lease_duration, avoid_ros_namespace_conventions``; durations are
``{sec, nsec}`` mappings. Policies are written as the rmw enum integers (the rosbag2 "version 8"
form): rosbag2 parses integers when a file carries no ``rosbag2`` metadata record — which is
the case for these files and for any file cut short by a crash — and ``rosbags`` and Foxglove
accept both integers and names. :func:`parse_qos_yaml` reads either form.

No rclpy import: profiles are plain dicts; :func:`profile_to_dict` duck-types an
``rclpy.qos.QoSProfile``.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import yaml

from .errors import QosProfileError

INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE as nanoseconds

# rmw enum values (rmw/types.h, rclpy.qos policies use the same numbers)
HISTORY = {"system_default": 0, "keep_last": 1, "keep_all": 2, "unknown": 3}
RELIABILITY = {
    "system_default": 0, "reliable": 1, "best_effort": 2, "unknown": 3, "best_available": 4,
}
DURABILITY = {
    "system_default": 0, "transient_local": 1, "volatile": 2, "unknown": 3, "best_available": 4,
}
LIVELINESS = {
    "system_default": 0, "automatic": 1, "manual_by_node": 2, "manual_by_topic": 3, "unknown": 4,
    "best_available": 5,
}
_POLICIES = {
    "history": HISTORY,
    "reliability": RELIABILITY,
    "durability": DURABILITY,
    "liveliness": LIVELINESS,
}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def duration_to_yaml(ns: int) -> dict[str, int]:
    """Nanoseconds -> rosbag2 ``{sec, nsec}``; infinite (or beyond) -> RMW_DURATION_INFINITE;
    negative -> 0. Raises TypeError/ValueError for a value ``int()`` rejects."""
    ns = min(max(int(ns), 0), INFINITE_NS)
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def duration_from_yaml(value: Any) -> int:
    """rosbag2 ``{sec, nsec}`` (or plain nanoseconds) -> nanoseconds, saturated at infinite.

    The pre-Humble "infinite" encodings (sec 2147483647, or sec/nsec 0x7FFFFFFF...) map to
    ``INFINITE_NS``, as rosbag2 does. Raises QosProfileError (a ValueError) for a value that
    is not a number or such a mapping.
    """
    try:
        if isinstance(value, Mapping):
            sec, nsec = int(value.get("sec", 0)), int(value.get("nsec", 0))
            if sec >= 0x7FFFFFFF:
                return INFINITE_NS
            return min(sec * 1_000_000_000 + nsec, INFINITE_NS)
        return min(int(value or 0), INFINITE_NS)
    except (TypeError, ValueError):
        raise QosProfileError(f"duration: not nanoseconds or {{sec, nsec}}: {value!r}") from None


def _policy_int(name: str, value: Any) -> int:
    """Policy ``name`` as its rmw integer (unknown names -> ``unknown``); QosProfileError for
    a value that is neither a name nor an integer."""
    table = _POLICIES[name]
    if isinstance(value, str):
        key = value.strip().lower()
        if key.isdigit():
            return int(key)
        return table.get(key, table["unknown"])
    try:
        return int(value)
    except (TypeError, ValueError):
        raise QosProfileError(f"{name}: not a policy name or integer: {value!r}") from None


def make_profile(
    *,
    history: int = 1,
    depth: int = 10,
    reliability: int = 1,
    durability: int = 2,
    deadline_ns: int = INFINITE_NS,
    lifespan_ns: int = INFINITE_NS,
    liveliness: int = 1,
    liveliness_lease_duration_ns: int = INFINITE_NS,
    avoid_ros_namespace_conventions: bool = False,
) -> dict[str, Any]:
    """A profile dict in the stored layout (defaults: keep_last 10, reliable, volatile).

    Raises TypeError/ValueError for a value ``int()`` rejects.
    """
    return {
        "history": int(history),
        "depth": int(depth),
        "reliability": int(reliability),
        "durability": int(durability),
        "deadline": duration_to_yaml(deadline_ns),
        "lifespan": duration_to_yaml(lifespan_ns),
        "liveliness": int(liveliness),
        "liveliness_lease_duration": duration_to_yaml(liveliness_lease_duration_ns),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def profile_to_dict(profile: Any) -> dict[str, Any]:
    """An ``rclpy.qos.QoSProfile`` (duck-typed) -> stored profile dict.

    Raises AttributeError for an object without the QoSProfile attributes.
    """
    return make_profile(
        history=int(profile.history),
        depth=int(profile.depth),
        reliability=int(profile.reliability),
        durability=int(profile.durability),
        deadline_ns=int(profile.deadline.nanoseconds),
        lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=int(profile.liveliness),
        liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def qos_yaml(profiles: Iterable[Mapping[str, Any]]) -> str:
    """Profiles -> the ``offered_qos_profiles`` YAML text (``""`` for no profiles, as rosbag2).

    Raises yaml.representer.RepresenterError for values YAML cannot represent.
    """
    items = [dict(p) for p in profiles]
    if not items:
        return ""
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False)


def parse_qos_yaml(text: str) -> list[dict[str, Any]]:
    """``offered_qos_profiles`` YAML (integer or string policies) -> normalised profile dicts.

    Durations come back as nanoseconds under ``<name>_ns`` keys, policies as rmw integers.
    Raises QosProfileError (a ValueError) naming the argument for text that is not such a
    list, or a policy or duration that is not a name or number.
    """
    if not text or not text.strip():
        return []
    try:
        items = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise QosProfileError(f"text: offered_qos_profiles is not YAML: {exc}") from None
    if not isinstance(items, list) or not all(isinstance(i, Mapping) for i in items):
        raise QosProfileError("text: offered_qos_profiles must be a YAML list of mappings")
    out = []
    for item in items:
        prof: dict[str, Any] = {
            name: _policy_int(name, item.get(name, "unknown")) for name in _POLICIES
        }
        try:
            prof["depth"] = int(item.get("depth", 0) or 0)
        except (TypeError, ValueError):
            raise QosProfileError(f"text: depth is not an integer: {item.get('depth')!r}") from None
        for name in _DURATIONS:
            prof[f"{name}_ns"] = duration_from_yaml(item.get(name, INFINITE_NS))
        avoid = item.get("avoid_ros_namespace_conventions", False)
        prof["avoid_ros_namespace_conventions"] = bool(avoid)
        out.append(prof)
    return out


def adapt_request_to_offers(offers: Iterable[Mapping[str, Any]]) -> tuple[int, int]:
    """(reliability, durability) compatible with every profile in ``offers``.

    As rosbag2: reliable only if every publisher offers reliable, transient_local only if every
    publisher offers it; otherwise best_effort / volatile. No offers: reliable, volatile.
    The recorder requests this from live publishers; replay offers it for the recorded
    profiles (``parse_qos_yaml`` output), so latched topics stay latched. Raises KeyError
    for an offer without ``reliability`` or ``durability``.
    """
    items = list(offers)
    if not items:
        return RELIABILITY["reliable"], DURABILITY["volatile"]
    reliable = all(int(o["reliability"]) == RELIABILITY["reliable"] for o in items)
    latched = all(int(o["durability"]) == DURABILITY["transient_local"] for o in items)
    return (
        RELIABILITY["reliable"] if reliable else RELIABILITY["best_effort"],
        DURABILITY["transient_local"] if latched else DURABILITY["volatile"],
    )
