# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""nodes.process: the one main loop of the five node executables.

try_shutdown (the race between the node's shutdown and a concurrent one), the executor choice,
and run_node itself with an in-process node: its hooks in order, its exit code, start-up and
run-time errors as one log line with exit code 1.
"""
from __future__ import annotations

import signal

import pytest

from quad_mpc_ros.nodes import process


def _racing_shutdown(monkeypatch, context_ok_after: bool):
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError

    def try_shutdown():  # the context was shut down between rclpy's check and its shutdown
        raise RCLError("failed to shutdown: rcl_shutdown already called on the given context")

    monkeypatch.setattr(rclpy, "try_shutdown", try_shutdown)
    monkeypatch.setattr(rclpy, "ok", lambda: context_ok_after)


def test_a_context_already_shut_down_is_a_clean_stop(monkeypatch):
    _racing_shutdown(monkeypatch, context_ok_after=False)
    process.try_shutdown()  # mpc_node exited 1 with this traceback under bring-up (flaky)


def test_a_shutdown_that_really_failed_still_raises(monkeypatch):
    from rclpy._rclpy_pybind11 import RCLError

    _racing_shutdown(monkeypatch, context_ok_after=True)
    with pytest.raises(RCLError):
        process.try_shutdown()


def test_executor_name_default_single_and_unknown():
    assert process.executor_name({}) == "events"
    assert process.executor_name({process.EXECUTOR_ENV: " Single "}) == "single"
    with pytest.raises(ValueError, match=process.EXECUTOR_ENV):
        process.executor_name({process.EXECUTOR_ENV: "multi"})


def test_help_is_printed_without_ros(capsys):
    assert process.print_help_if_requested(["exe", "--help"], "Topics: odom.", "plant_node")
    out = capsys.readouterr().out
    assert out.startswith("usage: ros2 run quad_mpc_ros plant_node") and "Topics: odom." in out
    assert not process.print_help_if_requested(["exe", "--ros-args", "-h"], "x", "plant_node")


@pytest.fixture
def isolated_default_context(ros, monkeypatch):
    """run_node uses rclpy's default context: put it in the test's own domain."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros.domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return ros


def _counting_node(calls: list[str], stop_after: int, code: int, fail_in_start: bool = False):
    from rclpy.node import Node

    class Counting(process.ProcessHooks, Node):
        def __init__(self) -> None:
            super().__init__("process_test")
            self.ticks = 0
            self.create_timer(0.01, self._tick)

        def _tick(self) -> None:
            self.ticks += 1

        def start(self) -> None:
            calls.append("start")
            if fail_in_start:
                raise OSError("disk gone")

        def exit_code(self) -> int | None:
            return code if self.ticks >= stop_after else None

        def finish(self, spin_once) -> None:
            before = self.ticks
            while self.ticks == before:  # the loop's executor still spins the node here
                spin_once(0.05)
            calls.append("finish")

        def close(self) -> None:
            calls.append("close")

    return Counting()


@pytest.mark.parametrize("executor", process.EXECUTORS)
def test_run_node_spins_until_the_node_is_done_then_finishes_and_closes(isolated_default_context,
                                                                        monkeypatch, executor):
    monkeypatch.setenv(process.EXECUTOR_ENV, executor)
    calls: list[str] = []
    handler = signal.getsignal(signal.SIGINT)
    program = process.NodeProgram(lambda: _counting_node(calls, stop_after=5, code=3), "process_test")
    assert process.run_node(program, ["process_test"]) == 3
    assert calls == ["start", "finish", "close"]
    assert signal.getsignal(signal.SIGINT) is handler  # the stop handlers are put back


def test_run_node_start_up_and_run_time_errors_exit_1(isolated_default_context, capfd):
    def bad():
        raise ValueError("parameter 'dt' must be > 0, got -1.0")

    assert process.run_node(process.NodeProgram(bad, "process_test"), ["process_test"]) == 1
    assert "invalid configuration: parameter 'dt' must be > 0" in capfd.readouterr().err
    calls: list[str] = []
    program = process.NodeProgram(lambda: _counting_node(calls, 5, 0, fail_in_start=True), "process_test",
                                  error_line=lambda exc: f"cannot record: {exc}", fatal=False,
                                  executor="single", run_errors=(OSError,))
    assert process.run_node(program, ["process_test"]) == 1
    assert "cannot record: disk gone" in capfd.readouterr().err
    assert calls == ["start", "close"]  # no finish after an error, but always closed


class _Pub:
    """A publisher stand-in: ``wait_for_all_acked`` records its timeout (s) and answers."""

    def __init__(self, answer, log: list[float]) -> None:
        self.answer, self.log = answer, log

    def wait_for_all_acked(self, timeout) -> bool:
        self.log.append(timeout.nanoseconds * 1e-9)
        if isinstance(self.answer, Exception):
            raise self.answer
        return self.answer


class _Node:
    def __init__(self, *pubs) -> None:
        self.publishers = list(pubs)


def test_flush_publishers_waits_for_every_publisher_within_one_budget():
    log: list[float] = []
    node = _Node(_Pub(True, log), _Pub(RuntimeError("context invalid"), log), _Pub(True, log))
    assert process.flush_publishers(node, 1.0) is True  # a failing publisher is skipped
    assert len(log) == 3 and all(0.0 < t <= 1.0 for t in log) and log == sorted(log, reverse=True)
    log.clear()
    assert process.flush_publishers(_Node(_Pub(False, log), _Pub(True, log)), 1.0) is False
    assert len(log) == 1  # not acknowledged in time: the budget is spent, the rest not waited for


def test_run_node_flushes_the_publishers_between_finish_and_close(isolated_default_context, monkeypatch):
    """The last samples reach a reliable reader (a recorder) before the node is closed."""
    calls: list[str] = []
    monkeypatch.setattr(process, "flush_publishers", lambda node, *a: calls.append("flush"))
    program = process.NodeProgram(lambda: _counting_node(calls, stop_after=5, code=0), "process_test")
    assert process.run_node(program, ["process_test"]) == 0
    assert calls == ["start", "finish", "flush", "close"]
