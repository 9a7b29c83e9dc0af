# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""mcap_io.recording: receive/publish times and the recorder's stop-on-disk-error sink (ROS-free)."""
from __future__ import annotations

from quad_mpc_ros.mcap_io.qos import make_profile
from quad_mpc_ros.mcap_io.reader import LogReader
from quad_mpc_ros.mcap_io.recording import RecordingSink, message_times
from quad_mpc_ros.mcap_io.writer import McapLogWriter

STRING = "std_msgs/msg/String"


class ListLogger:
    """Collects log lines by level."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, message: str) -> None:
        self.lines.append(("info", message))

    def error(self, message: str) -> None:
        self.lines.append(("error", message))


def test_message_times_follow_rosbag2():
    assert message_times({"received_timestamp": 20, "source_timestamp": 10}) == (20, 10)
    assert message_times({"received_timestamp": 20, "source_timestamp": 0}) == (20, 20)
    assert message_times({}, now_ns=lambda: 7) == (7, 7)  # middleware gave no times
    assert message_times(None, now_ns=lambda: 7) == (7, 7)


def test_sink_writes_readable_messages_with_their_times(tmp_path):
    path = tmp_path / "a.mcap"
    writer = McapLogWriter(path)
    writer.add_topic("/s", STRING, [make_profile()])
    sink, log = RecordingSink(writer, path), ListLogger()
    payloads = [bytes([0, 1, 0, 0, 2, 0, 0, 0, 65 + k, 0]) for k in range(3)]
    for k, data in enumerate(payloads):
        assert sink.record("/s", data, {"received_timestamp": 1000 + k, "source_timestamp": 500 + k}, log)
    sink.poll(log)
    assert sink.status(1, 3.4).startswith("3 messages on 1 topics, ")
    sink.close(log)
    sink.close(log)  # idempotent: one "closed" line
    assert [lvl for lvl, _ in log.lines] == ["info"] and "3 messages on 1 topics" in log.lines[0][1]
    msgs = list(LogReader(path).messages())
    assert [m.data for m in msgs] == payloads
    assert [(m.log_time, m.publish_time) for m in msgs] == [(1000, 500), (1001, 501), (1002, 502)]


class FullDisk:
    """A writer whose disk fills up after ``room`` messages."""

    closed = False

    def __init__(self, room: int) -> None:
        self.room, self.written = room, 0

    def write(self, topic, data, log_time, publish_time):
        if self.written >= self.room:
            raise OSError(28, "No space left on device")
        self.written += 1

    def poll(self):
        raise AssertionError("poll after a failure")


def test_sink_stops_at_the_first_disk_error_and_says_so_once(tmp_path):
    sink, log = RecordingSink(FullDisk(room=2), tmp_path / "x.mcap"), ListLogger()
    results = [sink.record("/s", b"x", {"received_timestamp": 1}, log) for _ in range(5)]
    assert results == [True, True, False, False, False]
    assert sink.failed
    sink.poll(log)  # no writer call once failed
    errors = [m for lvl, m in log.lines if lvl == "error"]
    assert len(errors) == 1 and "No space left" in errors[0] and "recording stopped" in errors[0]


def test_close_reports_an_error_instead_of_raising(tmp_path):
    class Broken:
        closed = False

        def close(self):
            raise OSError(5, "I/O error")

    sink, log = RecordingSink(Broken(), tmp_path / "y.mcap"), ListLogger()
    sink.close(log)
    assert log.lines == [("error", f"cannot finish {tmp_path / 'y.mcap'}: [Errno 5] I/O error")]


class _FakeQueue:
    """A subscription backlog: each spin takes one message until it is empty."""

    def __init__(self, backlog: int) -> None:
        self.backlog, self.written, self.spins = backlog, 0, 0

    def spin_once(self) -> None:
        self.spins += 1
        if self.backlog:
            self.backlog -= 1
            self.written += 1


def test_drain_takes_the_whole_backlog_then_stops_once_quiet():
    from quad_mpc_ros.mcap_io.recording import drain_until_quiet

    q = _FakeQueue(backlog=25)
    drain_until_quiet(q.spin_once, lambda: q.written, lambda: True, quiet_s=0.05, max_s=10.0)
    assert q.written == 25 and q.backlog == 0
    assert q.spins > 25  # kept spinning while quiet, then returned (long before max_s)


def test_drain_ends_when_the_context_goes_down_or_at_the_deadline():
    from quad_mpc_ros.mcap_io.recording import drain_until_quiet

    q = _FakeQueue(backlog=1000)
    drain_until_quiet(q.spin_once, lambda: q.written, lambda: q.spins < 3, quiet_s=1.0, max_s=10.0)
    assert q.spins == 3
    endless = _FakeQueue(backlog=10**9)  # never quiet: only the deadline ends it
    drain_until_quiet(endless.spin_once, lambda: endless.written, lambda: True, quiet_s=1.0, max_s=0.05)
    assert 0 < endless.written < 10**9
