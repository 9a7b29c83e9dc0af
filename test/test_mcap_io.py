# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""MCAP layer without ROS processes: definitions, QoS metadata, writer/reader, recovery, CLI.

Independent references: the ``rosbags`` library (its own MCAP reader, CDR deserialiser and
RIHS01 hash computed from the embedded definition), the type-description ``.json`` files the
ROS build generated, and ``rclpy.serialization`` for the CDR bytes.
"""
from __future__ import annotations

import inspect
import shutil
from pathlib import Path

import pytest

import quad_mpc_ros.mcap_io as mcap_io
from quad_mpc_ros.core.errors import QuadMpcError
from quad_mpc_ros.mcap_io import definitions as defs
from quad_mpc_ros.mcap_io import errors, qos
from quad_mpc_ros.mcap_io.reader import LogReader, McapLogError, TruncatedLogError, deserialize_ros
from quad_mpc_ros.mcap_io.recover import recover
from quad_mpc_ros.mcap_io.writer import McapLogWriter, WriterOptions

# rosbags, the independent reader these tests compare against, comes from pip (rosdep key
# python3-rosbags-pip): an install without it skips those checks with this reason.
NO_ROSBAGS = "rosbags (test dependency, rosdep key python3-rosbags-pip) is not installed"

TYPES = {
    "/odom": "nav_msgs/msg/Odometry",
    "/cmd/wrench": "geometry_msgs/msg/WrenchStamped",
    "/mpc/perturbation": "std_msgs/msg/Float64MultiArray",
    "/mpc/predicted_path": "nav_msgs/msg/Path",
    "/mpc/status": "diagnostic_msgs/msg/DiagnosticArray",
}


# -- sample messages --------------------------------------------------------------------------
def sample_messages(k: int) -> dict[str, object]:
    """One message per topic in TYPES, with values depending on ``k`` in every field kind."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMsg
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    odom = Odometry()
    odom.header.stamp.sec, odom.header.stamp.nanosec = 100 + k, 5_000 * k
    odom.header.frame_id = "world"
    odom.child_frame_id = "base_link"
    odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = 0.1 * k, -0.2 * k, 1.5
    odom.pose.pose.orientation.w = 1.0
    odom.pose.covariance[0] = 1e-3 * (k + 1)
    odom.pose.covariance[35] = 7.0 + k
    odom.twist.twist.linear.x = 0.25 * k
    odom.twist.twist.angular.z = -0.125 * k
    wrench = WrenchStamped()
    wrench.header = odom.header
    wrench.wrench.force.z = 9.81 + k
    wrench.wrench.torque.x, wrench.wrench.torque.y, wrench.wrench.torque.z = 0.01 * k, -0.02, 0.003 * k
    pert = Float64MultiArray()
    pert.layout.dim = [
        MultiArrayDimension(label="step", size=3, stride=12),
        MultiArrayDimension(label="input", size=4, stride=4),
    ]
    pert.data = [float(i * (k + 1)) / 7.0 for i in range(12)]
    path = PathMsg()
    path.header = odom.header
    for i in range(3):
        ps = PoseStamped()
        ps.header = odom.header
        ps.pose.position.x = float(i + k)
        ps.pose.orientation.w = 1.0
        path.poses.append(ps)
    diag = DiagnosticArray()
    diag.header = odom.header
    diag.status = [
        DiagnosticStatus(
            level=DiagnosticStatus.WARN, name="mpc", message=f"iteration {k}", hardware_id="osqp",
            values=[
                KeyValue(key="solve_time_ms", value=str(0.5 * k)), KeyValue(key="status", value="solved"),
            ],
        )
    ]
    return {"/odom": odom, "/cmd/wrench": wrench, "/mpc/perturbation": pert,
            "/mpc/predicted_path": path, "/mpc/status": diag}


def write_sample_log(
    path: Path, count: int = 4, options: WriterOptions | None = None
) -> list[tuple[str, bytes, int]]:
    """Write ``count`` rounds of sample messages; returns [(topic, cdr, log_time)] in order."""
    from rclpy.serialization import serialize_message

    written = []
    with McapLogWriter(path, options) as writer:
        for topic, type_name in TYPES.items():
            writer.add_topic(topic, type_name, [qos.make_profile()])
        t = 1_700_000_000_000_000_000
        for k in range(count):
            for topic, msg in sample_messages(k).items():
                t += 1_000_000
                data = serialize_message(msg)
                writer.write(topic, data, t, t - 500)
                written.append((topic, data, t))
    return written


# -- definitions ----------------------------------------------------------------------------
def test_msg_dependencies_parses_fields_not_comments_or_constants():
    text = (
        "# comment naming geometry_msgs/Pose\n"
        "byte OK=0\n"
        "string<=8 name   # bounded\n"
        "std_msgs/Header header\n"
        "KeyValue[] values\n"
        "geometry_msgs/Point[3] corners\n"
        "float64[36] covariance\n"
        "builtin_interfaces/msg/Time stamp\n"
    )
    deps = defs.msg_dependencies(text, "diagnostic_msgs")
    assert deps == sorted(
        ["builtin_interfaces/Time", "diagnostic_msgs/KeyValue", "geometry_msgs/Point", "std_msgs/Header"]
    )


@pytest.mark.parametrize("bad", ["", "Odometry", "nav_msgs/msg/", "nav_msgs/foo/Odometry", "1pkg/Type"])
def test_split_type_name_rejects_malformed(bad):
    with pytest.raises(errors.TypeNameError, match="type_name") as info:
        defs.split_type_name(bad)
    assert isinstance(info.value, ValueError)  # callers that catch ValueError keep working


@pytest.mark.parametrize("type_name", [*TYPES.values(), "rosgraph_msgs/msg/Clock", "rcl_interfaces/msg/Log"])
def test_full_definition_hash_matches_ros_build(type_name):
    """rosbags' RIHS01 of our concatenated text == the hash the ROS build generated."""
    typesys = pytest.importorskip("rosbags.typesys", reason=NO_ROSBAGS)

    cache = defs.DefinitionCache()
    definition = cache.definition(type_name)
    assert definition.encoding == defs.ENCODING_MSG
    store = typesys.get_typestore(typesys.Stores.EMPTY)
    store.register(typesys.get_types_from_msg(definition.text, type_name))
    expected = cache.type_hash(type_name)
    assert expected and expected.startswith("RIHS01_")
    assert store.hash_rihs01(type_name) == expected


def test_full_definition_layout_matches_rosbag2_convention():
    """Own text first, then each dependency once after an ``=`` line and ``MSG: pkg/Type``."""
    text = defs.full_definition("nav_msgs/msg/Odometry").text
    share = defs.DefinitionCache().share_dir("nav_msgs")
    assert text.startswith((share / "msg" / "Odometry.msg").read_text())
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert len(headers) == len(set(headers))
    assert text.count(defs.SEPARATOR) == len(headers)
    # depth first, dependencies of one file sorted: Header's Time comes right after Header
    names = [h[5:] for h in headers]
    assert names[:2] == ["geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose"]
    assert names.index("builtin_interfaces/Time") == names.index("std_msgs/Header") + 1
    assert {"geometry_msgs/Twist", "geometry_msgs/Vector3", "geometry_msgs/Quaternion"} <= set(names)


def test_missing_definition_gives_empty_schema_not_crash():
    cache = defs.DefinitionCache()
    with pytest.raises(errors.DefinitionNotFoundError):
        cache.definition("no_such_pkg/msg/Thing")
    assert defs.DefinitionNotFoundError is errors.DefinitionNotFoundError  # old import path
    empty = cache.definition_or_empty("no_such_pkg/msg/Thing")
    assert empty.encoding == defs.ENCODING_NONE and empty.text == ""


# -- QoS metadata ---------------------------------------------------------------------------
def test_qos_yaml_round_trip_and_rosbags_reads_it():
    parse_qos = pytest.importorskip("rosbags.rosbag2.metadata", reason=NO_ROSBAGS).parse_qos

    profiles = [
        qos.make_profile(reliability=2, durability=1, depth=5, deadline_ns=1_500_000_000),
        qos.make_profile(),
    ]
    text = qos.qos_yaml(profiles)
    back = qos.parse_qos_yaml(text)
    assert [p["reliability"] for p in back] == [2, 1]
    assert [p["durability"] for p in back] == [1, 2]
    assert back[0]["deadline_ns"] == 1_500_000_000
    assert back[1]["deadline_ns"] == qos.INFINITE_NS
    theirs = parse_qos(text)
    assert [q.reliability.value for q in theirs] == [2, 1]
    assert [q.durability.value for q in theirs] == [1, 2]
    assert theirs[0].deadline.sec == 1 and theirs[0].deadline.nsec == 500_000_000


def test_parse_qos_yaml_accepts_rosbag2_string_form_and_rejects_garbage():
    text = (
        "- history: keep_last\n  depth: 10\n  reliability: best_effort\n  durability: transient_local\n"
        "  deadline: {sec: 2147483647, nsec: 4294967295}\n  lifespan: {sec: 0, nsec: 10}\n"
        "  liveliness: automatic\n  liveliness_lease_duration: {sec: 1, nsec: 0}\n"
        "  avoid_ros_namespace_conventions: false\n"
    )
    (p,) = qos.parse_qos_yaml(text)
    assert (p["history"], p["reliability"], p["durability"], p["liveliness"]) == (1, 2, 1, 1)
    assert p["deadline_ns"] == qos.INFINITE_NS  # pre-Humble "infinite" spelling
    assert p["lifespan_ns"] == 10 and p["liveliness_lease_duration_ns"] == 1_000_000_000
    assert qos.parse_qos_yaml("") == []
    with pytest.raises(errors.QosProfileError, match="text"):
        qos.parse_qos_yaml("just a string")
    with pytest.raises(errors.QosProfileError, match="text"):
        qos.parse_qos_yaml("- [unclosed")


@pytest.mark.parametrize(
    "item, field",
    [
        ("depth: many", "depth"),
        ("reliability: [1, 2]", "reliability"),
        ("deadline: {sec: soon, nsec: 0}", "duration"),
        ("lifespan: later", "duration"),
    ],
)
def test_parse_qos_yaml_rejects_bad_values_with_a_value_error(item, field):
    with pytest.raises(errors.QosProfileError, match=field) as info:
        qos.parse_qos_yaml(f"- history: keep_last\n  {item}\n")
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    "offers, expected",
    [
        ([], (1, 2)),
        ([(1, 2), (1, 2)], (1, 2)),
        ([(1, 1), (1, 1)], (1, 1)),
        ([(1, 1), (2, 2)], (2, 2)),
        ([(2, 1)], (2, 1)),
        ([(1, 1), (1, 2)], (1, 2)),
    ],
)
def test_adapt_request_to_offers(offers, expected):
    profiles = [qos.make_profile(reliability=r, durability=d) for r, d in offers]
    assert qos.adapt_request_to_offers(profiles) == expected


# -- writer / reader ------------------------------------------------------------------------
def test_round_trip_own_reader_rclpy_and_rosbags(tmp_path):
    highlevel = pytest.importorskip("rosbags.highlevel", reason=NO_ROSBAGS)

    path = tmp_path / "log.mcap"
    written = write_sample_log(path, count=3)
    reader = LogReader(path)
    assert reader.complete and reader.profile == "ros2"
    assert reader.message_count == len(written)
    topics = reader.topics
    assert {t: i.type_name for t, i in topics.items()} == TYPES
    assert all(i.message_count == 3 and i.schema_encoding == "ros2msg" for i in topics.values())
    got = list(reader.messages())
    assert [(m.topic, m.data, m.log_time) for m in got] == written
    assert all(m.publish_time == m.log_time - 500 for m in got)
    expected = [sample_messages(k) for k in range(3)]
    per_topic: dict[str, int] = {}
    for m in got:
        k = per_topic[m.topic] = per_topic.get(m.topic, -1) + 1
        assert deserialize_ros(m) == expected[k][m.topic]
    # ROS-free decode from the embedded schema
    dyn = [reader.decode(m) for m in got if m.topic == "/mpc/status"]
    assert dyn[2].status[0].values[0].value == "1.0" and dyn[2].status[0].message == "iteration 2"

    with highlevel.AnyReader([path]) as ar:
        assert {c.topic: c.msgtype for c in ar.connections} == TYPES
        for c in ar.connections:
            assert ar.typestore.hash_rihs01(c.msgtype) == topics[c.topic].type_hash
        seen = [(c.topic, ar.deserialize(raw, c.msgtype)) for c, _t, raw in ar.messages()]
    odoms = [m for t, m in seen if t == "/odom"]
    assert [o.pose.pose.position.x for o in odoms] == pytest.approx([0.0, 0.1, 0.2])
    assert odoms[2].pose.covariance[35] == 9.0 and odoms[1].child_frame_id == "base_link"
    perts = [m for t, m in seen if t == "/mpc/perturbation"]
    assert [d.label for d in perts[1].layout.dim] == ["step", "input"]
    assert list(perts[1].data) == pytest.approx([i * 2 / 7.0 for i in range(12)])
    paths = [m for t, m in seen if t == "/mpc/predicted_path"]
    assert [p.pose.position.x for p in paths[2].poses] == [2.0, 3.0, 4.0]
    wrenches = [m for t, m in seen if t == "/cmd/wrench"]
    assert wrenches[1].wrench.force.z == pytest.approx(10.81)


def test_chunks_close_on_interval_and_size(tmp_path):
    """Interval bound with a fake clock; size bound with a tiny chunk_size."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    now = [0.0]
    data = serialize_message(String(data="x" * 50))
    with McapLogWriter(tmp_path / "t.mcap", WriterOptions(chunk_interval_s=1.0), clock=lambda: now[0]) as w:
        w.add_topic("/s", "std_msgs/msg/String")
        for i in range(30):  # 0.1 s apart: a chunk closes at 1.0, 2.0 s
            now[0] = 0.1 * i
            w.write("/s", data, 1 + i)
        assert w.chunks_closed == 2
        now[0] = 10.0
        assert w.poll() and w.chunks_closed == 3
        assert not w.poll()
    with McapLogWriter(tmp_path / "s.mcap", WriterOptions(chunk_size=500, chunk_interval_s=1e6)) as w:
        w.add_topic("/s", "std_msgs/msg/String")
        for i in range(40):
            w.write("/s", data, 1 + i)
        assert w.chunks_closed >= 40 * len(data) // 500 - 1


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"chunk_size": 0}, "chunk_size"),
        ({"chunk_size": "big"}, "chunk_size"),
        ({"chunk_interval_s": 0.0}, "chunk_interval_s"),
        ({"chunk_interval_s": float("nan")}, "chunk_interval_s"),
        ({"compression": "gzip"}, "compression"),
    ],
)
def test_writer_options_reject_bad_values(kwargs, field):
    with pytest.raises(errors.WriterOptionsError, match=field) as info:
        WriterOptions(**kwargs)
    assert isinstance(info.value, ValueError)


def test_writer_rejects_misuse(tmp_path):
    with McapLogWriter(tmp_path / "m.mcap") as w:
        w.add_topic("/a", "std_msgs/msg/String")
        with pytest.raises(errors.TopicError, match="type_name"):
            w.add_topic("/a", "std_msgs/msg/Float64")
        with pytest.raises(errors.TopicError, match="topic"):
            w.add_topic("relative", "std_msgs/msg/String")
        with pytest.raises(errors.UnknownTopicError, match="not registered") as info:
            w.write("/b", b"\x00\x01\x00\x00", 1)
        assert isinstance(info.value, KeyError)  # callers that catch KeyError keep working
        assert str(info.value).startswith("topic '/b'")  # a sentence, not a quoted repr
    with pytest.raises(errors.WriterClosedError, match="closed") as closed:
        w.write("/a", b"", 1)
    assert isinstance(closed.value, ValueError)
    with pytest.raises(errors.WriterClosedError):
        w.flush()
    assert w.poll() is False
    w.close()  # idempotent


def test_killed_writer_loses_only_the_open_chunk(tmp_path):
    """A copy of the file taken mid-write (what SIGKILL leaves) recovers every closed chunk."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    now = [0]
    path, snapshot = tmp_path / "live.mcap", tmp_path / "killed.mcap"
    w = McapLogWriter(path, WriterOptions(chunk_interval_s=5.0), clock=lambda: now[0])
    w.add_topic("/s", "std_msgs/msg/String")
    for i in range(23):  # one clock tick apart: chunks [0..5], [6..11], [12..17] close
        now[0] = i
        w.write("/s", serialize_message(String(data=f"m{i}")), 1000 + i)
    shutil.copy(path, snapshot)  # before close: no summary, open chunk still in memory
    w.close()
    with pytest.raises(TruncatedLogError, match="quad-mpc mcap recover"):
        LogReader(snapshot)
    partial = LogReader(snapshot, allow_truncated=True)
    kept = [m.log_time - 1000 for m in partial.messages()]
    assert kept == list(range(18))
    report = recover(snapshot, tmp_path / "rec.mcap")
    assert not report.input_complete and report.messages == len(kept)
    assert [m.log_time - 1000 for m in LogReader(tmp_path / "rec.mcap").messages()] == kept


def _truncation_points(size: int) -> list[int]:
    step = max(1, size // 40)
    return sorted(set(range(8, size, step)) | {size - 1, size - 8, size - 30})


def test_truncated_anywhere_recovers_a_prefix(tmp_path):
    """Cut a complete log at many offsets: readers refuse it clearly, recovery keeps a prefix."""
    highlevel = pytest.importorskip("rosbags.highlevel", reason=NO_ROSBAGS)

    full = tmp_path / "full.mcap"
    written = write_sample_log(full, count=6, options=WriterOptions(chunk_size=1500))
    blob = full.read_bytes()
    previous = 0
    counts = []
    for cut in _truncation_points(len(blob)):
        part = tmp_path / "part.mcap"
        part.write_bytes(blob[:cut])
        with pytest.raises(McapLogError):
            LogReader(part)
        out = tmp_path / "out.mcap"
        report = recover(part, out)
        got = [(m.topic, m.data, m.log_time) for m in LogReader(out).messages()]
        assert got == written[: len(got)], f"cut at {cut}"
        assert report.messages == len(got) >= previous
        previous = len(got)
        counts.append(previous)
        with highlevel.AnyReader([out]) as ar:
            assert sum(1 for _ in ar.messages()) == len(got)
    assert counts[0] == 0  # cut inside the first chunk
    assert counts[-1] == len(written)  # cut in the summary: every chunk is intact
    assert len(set(counts)) >= 4  # chunk by chunk in between


def test_corrupt_chunk_stops_salvage_before_it(tmp_path):
    from mcap.reader import make_reader

    full = tmp_path / "full.mcap"
    written = write_sample_log(full, count=6, options=WriterOptions(chunk_size=1500))
    with open(full, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) >= 4
    third = chunks[2]
    before = sum(1 for _t, _d, t in written if t < third.message_start_time)
    blob = bytearray(full.read_bytes())
    start = third.chunk_start_offset + third.chunk_length - third.compressed_size // 2
    blob[start:start + 8] = bytes(b ^ 0xFF for b in blob[start:start + 8])
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(blob[: third.chunk_start_offset + third.chunk_length + 40]))
    report = recover(bad, tmp_path / "out.mcap")
    assert "corrupt" in report.problem
    got = [(m.topic, m.data, m.log_time) for m in LogReader(tmp_path / "out.mcap").messages()]
    assert got == written[:before] and before > 0


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "no such file"),
        (b"", "empty file"),
        (b"not an mcap file at all, just text\n" * 10, "not an MCAP file"),
        (b"\x89MCAP0\r\n" + bytes(range(256)) * 4, "truncated"),
    ],
)
def test_malformed_inputs_give_clear_errors(tmp_path, content, message):
    path = tmp_path / "x.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(McapLogError, match=message):
        LogReader(path)
    if content is None:
        with pytest.raises(McapLogError, match="no such file"):
            recover(path, tmp_path / "y.mcap")
    elif not content.startswith(b"\x89MCAP"):
        with pytest.raises(McapLogError, match="not an MCAP file"):
            recover(path, tmp_path / "y.mcap")
        assert not (tmp_path / "y.mcap").exists() and not (tmp_path / "y.mcap.partial").exists()


def test_random_bytes_never_raise_anything_but_mcap_errors(tmp_path):
    import random

    rng = random.Random(5)
    path = tmp_path / "r.mcap"
    for _ in range(30):
        body = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 400)))
        path.write_bytes(b"\x89MCAP0\r\n" + body if rng.random() < 0.7 else body)
        try:
            reader = LogReader(path, allow_truncated=True)
            list(reader.messages())
        except McapLogError:
            pass


def test_recover_refuses_to_overwrite_its_input_and_rewrites_complete_files(tmp_path):
    full = tmp_path / "full.mcap"
    written = write_sample_log(full, count=2)
    with pytest.raises(McapLogError, match="differ"):
        recover(full, full)
    with pytest.raises(errors.WriterOptionsError, match="chunk_size"):
        recover(full, tmp_path / "other.mcap", chunk_size=0)
    assert not (tmp_path / "other.mcap").exists()
    report = recover(full, tmp_path / "copy.mcap")
    assert report.input_complete and report.problem == "" and report.messages == len(written)
    copy = LogReader(tmp_path / "copy.mcap")
    assert {t: i.qos_profiles_yaml for t, i in copy.topics.items()} == {
        t: i.qos_profiles_yaml for t, i in LogReader(full).topics.items()
    }


# -- command line ---------------------------------------------------------------------------
def test_cli_info_and_recover(tmp_path, capsys):
    from quad_mpc_ros.cli import main

    full = tmp_path / "full.mcap"
    write_sample_log(full, count=5, options=WriterOptions(chunk_size=1500))
    blob = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(blob[: len(blob) * 2 // 3])
    assert main(["mcap", "info", str(full)]) == 0
    out = capsys.readouterr().out
    assert "complete" in out and "/mpc/predicted_path" in out and "RIHS01_" in out
    assert main(["mcap", "info", str(cut)]) == 1
    err = capsys.readouterr().err
    assert "truncated" in err and "quad-mpc mcap recover" in err
    assert main(["mcap", "recover", str(cut), str(tmp_path / "fixed.mcap")]) == 0
    assert "recovered" in capsys.readouterr().out
    assert LogReader(tmp_path / "fixed.mcap").complete
    assert main(["mcap", "recover", str(tmp_path / "missing.mcap"), str(tmp_path / "o.mcap")]) == 1
    assert "no such file" in capsys.readouterr().err


# -- exceptions -----------------------------------------------------------------------------
def _domain_errors() -> list[type[BaseException]]:
    return [
        obj for obj in vars(errors).values()
        if isinstance(obj, type) and issubclass(obj, BaseException) and obj.__module__ == errors.__name__
    ]


def test_every_domain_error_is_a_library_error_and_keeps_its_builtin_base():
    found = _domain_errors()
    assert len(found) >= 10
    for cls in found:
        assert issubclass(cls, errors.McapIoError) and issubclass(cls, QuadMpcError), cls
        if cls is not errors.McapIoError:
            assert issubclass(cls, (ValueError, KeyError, LookupError)), cls
    # the names callers import today stay importable from where they are, as the same class
    from quad_mpc_ros.mcap_io import reader

    assert reader.McapLogError is mcap_io.McapLogError is errors.McapLogError
    assert reader.TruncatedLogError is mcap_io.TruncatedLogError is errors.TruncatedLogError
    assert issubclass(errors.TruncatedLogError, errors.McapLogError)
    assert set(mcap_io.__all__) >= {cls.__name__ for cls in found}


def _public_callables():
    from quad_mpc_ros.mcap_io import reader, recover, writer

    for module in (defs, qos, reader, recover, writer):
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj):
                yield f"{module.__name__}.{name}", obj
            elif inspect.isclass(obj) and not issubclass(obj, BaseException):
                yield f"{module.__name__}.{name}", obj  # the class docstring covers __init__
                for meth_name, meth in vars(obj).items():
                    if not meth_name.startswith("_") and inspect.isfunction(meth):
                        yield f"{module.__name__}.{name}.{meth_name}", meth


def test_every_public_function_docstring_names_what_it_raises():
    """Every public function and method says what it raises (or that it raises nothing);
    plain dataclasses without validation are exempt (they raise only TypeError)."""
    plain_records = {"Definition", "ChannelInfo", "TopicInfo", "LogMessage", "ScanStatus", "RecoveryReport"}
    missing = []
    checked = 0
    for qualname, obj in _public_callables():
        if qualname.rsplit(".", 1)[-1] in plain_records:
            continue
        checked += 1
        if "raise" not in (inspect.getdoc(obj) or "").lower():
            missing.append(qualname)
    assert checked >= 25
    assert missing == []
