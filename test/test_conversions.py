# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""nodes.conversions: stamps, Odometry and Wrench <-> core arrays (no ROS graph needed).

The reused writers must give the same floats, bit for bit, as the message builders (the
lockstep cost depends on it); decoding checks against an independent rotation (scipy).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quad_mpc_ros.core.errors import ValidationError
from quad_mpc_ros.core.model import frames
from quad_mpc_ros.nodes import conversions as cv


def _fields(msg) -> list[float]:
    p, t = msg.pose.pose, msg.twist.twist
    return [p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
            p.orientation.z, p.orientation.w, t.linear.x, t.linear.y, t.linear.z,
            t.angular.x, t.angular.y, t.angular.z]


def test_stamps_round_trip_as_integers():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 123 * 100_000_000 + 7):
        stamp = cv.ns_to_stamp(ns)
        assert cv.stamp_to_ns(stamp) == ns and 0 <= stamp.nanosec < 1_000_000_000
    assert [cv.seconds_to_ns(k * 0.1) for k in (1, 3, 7)] == [100_000_000, 300_000_000, 700_000_000]
    assert cv.not_before(cv.ns_to_stamp(5), cv.ns_to_stamp(9)) == cv.ns_to_stamp(9)
    assert cv.not_before(cv.ns_to_stamp(9), None) == cv.ns_to_stamp(9)


def test_odometry_writer_bitwise_equal_to_state_to_odometry():
    rng = np.random.default_rng(3)
    writer = cv.OdometryWriter("odom", "body")
    for i in range(500):
        x = rng.normal(size=12) * rng.choice([1e-3, 1.0, 30.0])
        x[3:5] = rng.uniform(-1.5, 1.5, 2)
        stamp = cv.ns_to_stamp(i * 100_000_000)
        want = cv.state_to_odometry(x, stamp, "odom", "body")
        got = writer.fill(x.tolist(), stamp)
        assert _fields(got) == _fields(want)  # bit for bit: the lockstep cost depends on it
        assert got.header.stamp == want.header.stamp
        assert (got.header.frame_id, got.child_frame_id) == ("odom", "body")
        assert list(frames.state_to_odometry_floats(x.tolist())) == _fields(want)


def test_odometry_writer_keeps_non_finite_state_visible():
    x = np.arange(12, dtype=float) * 0.1
    x[7] = math.nan
    want = cv.state_to_odometry(x, cv.ns_to_stamp(0))
    got = cv.OdometryWriter().fill(x.tolist(), cv.ns_to_stamp(0))
    a, b = np.array(_fields(got)), np.array(_fields(want))
    assert np.array_equal(np.isnan(a), np.isnan(b)) and np.isnan(a[3:7]).all()
    assert np.array_equal(a[~np.isnan(a)], b[~np.isnan(b)])


def test_odometry_input_decodes_the_state_and_body_twist_once():
    x = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.7, 0.4, 0.5, -0.6, 0.01, 0.02, -0.03])
    msg = cv.state_to_odometry(x, cv.ns_to_stamp(0))
    state, v_b, w_b = cv.odometry_input(msg)
    np.testing.assert_allclose(state, x, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(state, cv.odometry_to_state(msg))
    # the twist of the message is the body-frame one (REP-147): R^T v_world
    rot = Rotation.from_euler("ZYX", x[5:2:-1])
    np.testing.assert_allclose(v_b, rot.inv().apply(x[6:9]), atol=1e-12)
    assert w_b == [msg.twist.twist.angular.x, msg.twist.twist.angular.y, msg.twist.twist.angular.z]


def test_unusable_odometry_is_a_validation_error_with_the_reason():
    msg = cv.state_to_odometry(np.zeros(12), cv.ns_to_stamp(0))
    msg.pose.pose.orientation.w = 1.5
    with pytest.raises(ValidationError, match="quaternion norm 1.5"):
        cv.odometry_input(msg)
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.y = math.inf
    with pytest.raises(ValidationError, match="non-finite"):
        cv.odometry_to_state(msg)


def test_wrench_round_trip_and_writer_equal_to_builder():
    arm = 0.2
    u = [21.0, -0.5, 0.25, 0.01]
    msg = cv.u_to_wrench(u, arm, cv.ns_to_stamp(7), "body")
    assert (msg.wrench.force.z, msg.wrench.torque.x, msg.wrench.torque.y) == (21.0, arm * -0.5, arm * 0.25)
    assert msg.header.frame_id == "body" and cv.stamp_to_ns(msg.header.stamp) == 7
    np.testing.assert_allclose(cv.wrench_to_u(msg, arm), u, rtol=1e-15)
    writer = cv.WrenchWriter(arm, "body")
    assert writer.fill(np.array(u), cv.ns_to_stamp(7)) == msg


def _random_odometry(rng: np.random.Generator, frame_id: str, child: str):
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame_id, child
    stamp = msg.header.stamp
    stamp.sec, stamp.nanosec = int(rng.integers(-2**31, 2**31)), int(rng.integers(10**9))
    p, t = msg.pose.pose, msg.twist.twist
    for v in (p.position, t.linear, t.angular):
        v.x, v.y, v.z = (float(e) for e in rng.normal(size=3) * 100.0)
    o = p.orientation
    o.x, o.y, o.z, o.w = (float(e) for e in rng.normal(size=4))
    msg.pose.covariance = rng.normal(size=36)  # skipped by the decoder, must not shift the twist
    msg.twist.covariance = rng.normal(size=36)
    return msg


# every padding case of the two strings before the 8-byte aligned doubles
FRAME_IDS = ["", "a", "ab", "abc", "abcd", "world", "odom_ned_frame", "wörld"]


def test_decode_odometry_gives_the_fields_of_rclpy_deserialisation():
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message

    rng = np.random.default_rng(11)
    for frame_id in FRAME_IDS:
        for child in FRAME_IDS:
            data = serialize_message(_random_odometry(rng, frame_id, child))
            got = cv.decode_odometry(data)
            want = deserialize_message(data, Odometry)
            assert got == cv.odometry_fields(want)  # floats bit for bit, stamp, frame ids
            assert (got.frame_id, got.child_frame_id) == (frame_id, child)
            assert got.stamp == want.header.stamp and got.stamp_ns == cv.stamp_to_ns(want.header.stamp)
            assert list(got.position + got.orientation + got.linear + got.angular) == _fields(want)


def _big_endian_odometry(frame_id: str, child: str, values: list[float]) -> bytes:
    """An independent plain-CDR big-endian encoder (the layout of docs: XCDR1 alignment)."""
    import struct

    out = bytearray(b"\x00\x00\x00\x00") + struct.pack(">iI", 7, 9)
    for name in (frame_id, child):
        while (len(out) - 4) % 4:
            out += b"\x00"
        raw = name.encode() + b"\x00"
        out += struct.pack(">I", len(raw)) + raw
    while (len(out) - 4) % 8:
        out += b"\x00"
    return bytes(out + struct.pack(">7d", *values[:7]) + bytes(288) + struct.pack(">6d", *values[7:])
                 + bytes(288))


def test_decode_odometry_reads_big_endian_cdr_too():
    values = [float(v) for v in range(1, 14)]
    got = cv.decode_odometry(_big_endian_odometry("map", "base", values))
    assert (got.sec, got.nanosec, got.frame_id, got.child_frame_id) == (7, 9, "map", "base")
    assert list(got.position + got.orientation + got.linear + got.angular) == values


def test_undecodable_odometry_bytes_are_a_validation_error():
    from rclpy.serialization import serialize_message

    data = serialize_message(_random_odometry(np.random.default_rng(1), "world", "base_link"))
    for bad in (data[:40], data[:-8], data[:12] + b"\xff\xff\x00\x00" + data[16:], b"\x00\x07" + data[2:20]):
        with pytest.raises(ValidationError, match="does not decode"):
            cv.decode_odometry(bad)


def test_state_input_of_decoded_fields_equals_odometry_input_bitwise():
    from rclpy.serialization import serialize_message

    rng = np.random.default_rng(5)
    for _ in range(200):
        x = rng.normal(size=12)
        x[3:5] = rng.uniform(-1.4, 1.4, 2)
        msg = cv.state_to_odometry(x, cv.ns_to_stamp(int(rng.integers(10**12))))
        f = cv.decode_odometry(serialize_message(msg))
        state, v_b, w_b = cv.state_input(f.position, f.orientation, f.linear, f.angular)
        want, v_want, w_want = cv.odometry_input(msg)
        assert state.tolist() == want.tolist() and list(v_b) == v_want and list(w_b) == w_want
    assert cv.odometry_frame_mismatch(f, "world", "base_link") is None
    assert "'world' -> 'base_link'" in cv.odometry_frame_mismatch(f, "odom", "base_link")


def test_wrench_writer_serialize_equals_the_filled_message():
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import deserialize_message, serialize_message

    rng = np.random.default_rng(8)
    for frame_id in FRAME_IDS:
        writer = cv.WrenchWriter(0.2, frame_id)
        for _ in range(20):
            u = rng.normal(size=4) * 20.0
            sec, nanosec = int(rng.integers(-2**31, 2**31)), int(rng.integers(10**9))
            data = writer.serialize(u, sec, nanosec)
            want = writer.fill(u, Time(sec=sec, nanosec=nanosec))
            assert deserialize_message(data, WrenchStamped) == want  # floats bit for bit
            # the bytes of rclpy's serialisation, but for its padding (left uninitialised there)
            ref, n = serialize_message(want), 16 + len(frame_id.encode()) + 1
            pad = -(n - 4) % 8
            assert len(ref) == len(data) and ref[:n] == data[:n] and ref[n + pad:] == data[n + pad:]


def test_state_input_tells_huge_finite_values_from_non_finite_ones():
    ok = cv.state_input([1e308, 1e308, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0] * 3, [0.0] * 3)[0]  # sum overflows
    assert ok[0] == 1e308
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValidationError, match="non-finite"):
            cv.state_input([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, bad, 0.0], [0.0] * 3)


def test_state_input_names_the_part_of_the_wrong_length():
    parts = {"position": [0.0] * 3, "quaternion": [0.0, 0.0, 0.0, 1.0], "v_body": [0.0] * 3,
             "omega_body": [0.0] * 3}
    for name in parts:  # one part a float short, one a float long (13 numbers in all)
        bad = {**parts, name: parts[name][:-1]}
        with pytest.raises(ValidationError, match=name):
            cv.state_input(*bad.values())
    with pytest.raises(ValidationError, match="position"):
        cv.state_input([0.0] * 4, [0.0, 0.0, 0.0, 1.0], [0.0] * 2, [0.0] * 3)


def test_odometry_fields_make_stamp_is_the_stamp():
    f = cv.OdometryFields(12, 345, "odom", "base_link", (0.0,) * 3, (0.0, 0.0, 0.0, 1.0),
                          (0.0,) * 3, (0.0,) * 3)
    made = f.make_stamp()
    assert (made.sec, made.nanosec) == (12, 345) and made == f.stamp and made is not f.make_stamp()
