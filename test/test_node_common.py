"""nodes.common.try_shutdown: the race between the node's shutdown and rclpy's signal handler."""
from __future__ import annotations

import pytest


def _racing_shutdown(monkeypatch, context_ok_after: bool):
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError

    def try_shutdown():  # the signal handler shut the context down between check and shutdown
        raise RCLError("failed to shutdown: rcl_shutdown already called on the given context")

    monkeypatch.setattr(rclpy, "try_shutdown", try_shutdown)
    monkeypatch.setattr(rclpy, "ok", lambda: context_ok_after)


def test_a_context_already_shut_down_by_the_signal_handler_is_a_clean_stop(monkeypatch):
    from quad_mpc_ros.nodes import common

    _racing_shutdown(monkeypatch, context_ok_after=False)
    common.try_shutdown()  # mpc_node exited 1 with this traceback under bring-up (flaky)


def test_a_shutdown_that_really_failed_still_raises(monkeypatch):
    from rclpy._rclpy_pybind11 import RCLError

    from quad_mpc_ros.nodes import common

    _racing_shutdown(monkeypatch, context_ok_after=True)
    with pytest.raises(RCLError):
        common.try_shutdown()
