# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The process ``main`` of every node executable: :func:`run_node` (one loop for all five).

``run_node`` initialises rclpy without its signal handlers; SIGINT and SIGTERM set a flag that
the loop looks at between callbacks, so no KeyboardInterrupt lands inside a callback (the
events executor would log it as a fatal error; in the recorder it could hit the MCAP writer in
the middle of a chunk). The loop spins until the flag is set, the context shuts down or the
node reports an exit code (:meth:`ProcessHooks.exit_code`); then the node finishes
(:meth:`ProcessHooks.finish`, e.g. the recorder drains its queues), its reliable publishers wait
(1 s at most) until their readers acknowledged what was published, and it is closed and destroyed,
and the process exits with that code (0 after a signal). An error of the program's
``startup_errors`` while constructing the node is logged as one clear line: exit code 1.

Executor: rclpy's ``EventsExecutor`` by default (about 0.3-0.4 ms less CPU per node per
lockstep step than ``SingleThreadedExecutor``, bench/ROS_LOOP.md), spun by ``spin_once``
because its ``spin()`` delivers no callback with these wheels; the environment variable
``QUAD_MPC_EXECUTOR=single`` (:data:`EXECUTOR_ENV`) selects the ``SingleThreadedExecutor``.
A program may fix its executor (the recorder and the replay use "single").
"""
from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .cli_help import usage_from_doc, wants_help

#: Environment variable choosing the executor of :func:`run_node`: one of :data:`EXECUTORS`.
EXECUTOR_ENV = "QUAD_MPC_EXECUTOR"
#: Executor names: "events" (default, rclpy.experimental EventsExecutor), "single".
EXECUTORS = ("events", "single")
#: spin_once timeout (s): how often the loop looks for a stop or an exit code when idle.
SPIN_PERIOD = 0.1
#: s a stopping node waits at most for its reliable readers' acknowledgements (flush_publishers).
FLUSH_TIMEOUT = 1.0
#: Signals that stop a node run by :func:`run_node` (exit code 0).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Errors that mean a bad configuration when raised while constructing a node (exit code 1).
STARTUP_ERRORS: tuple[type[BaseException], ...] = (ValueError, ParameterException, FileNotFoundError)


class ProcessHooks:
    """What :func:`run_node` asks of a node besides spinning it; the defaults do nothing.
    Node classes list it first among their bases (``class X(ProcessHooks, Node)``)."""

    def start(self) -> None:
        """Called once the node is in the executor, before the loop (e.g. start a worker)."""

    def exit_code(self) -> int | None:
        """None while the node wants to run; its exit code once it is done."""
        return None

    def finish(self, spin_once: Callable[[float], None]) -> None:
        """After the loop ended without an error: last work, ``spin_once(timeout_s)`` spins."""

    def close(self) -> None:
        """Release resources (always called before the node is destroyed)."""


@dataclass(frozen=True)
class NodeProgram:
    """How :func:`run_node` runs one node executable.

    ``factory``: builds the node (after ``rclpy.init``); ``name``: logger name of start-up
    errors; ``startup_errors``: exceptions of the construction that are a configuration
    problem, ``run_errors``: exceptions out of the spinning node reported the same way (none
    by default: a traceback); ``error_line``: the one log line for such an error (exit code
    1); ``fatal``: logged as FATAL (else ERROR); ``executor``: an :data:`EXECUTORS` name, None
    for :data:`EXECUTOR_ENV`.
    """

    factory: Callable[[], Node]
    name: str
    startup_errors: tuple[type[BaseException], ...] = STARTUP_ERRORS
    error_line: Callable[[BaseException], str] = lambda exc: f"invalid configuration: {exc}"
    fatal: bool = True
    executor: str | None = None
    run_errors: tuple[type[BaseException], ...] = ()


def print_help_if_requested(args: Sequence[str] | None, usage: str | None, executable: str,
                            extra: str = "") -> bool:
    """``--help`` / ``-h`` before any ``--ros-args`` in ``args`` (program name first; default
    ``sys.argv``): print the synopsis and ``usage`` (the module docstring) and return True,
    without touching ROS. Use first in ``main``: ``if print_help_if_requested(...): return 0``."""
    if not wants_help(sys.argv if args is None else args):
        return False
    sys.stdout.write(usage_from_doc(executable, usage, extra))
    return True


def executor_name(environ: Mapping[str, str] | None = None) -> str:
    """The executor :func:`run_node` uses, from ``QUAD_MPC_EXECUTOR`` (default "events").
    Raises ValueError for an unknown name."""
    env = os.environ if environ is None else environ
    value = env.get(EXECUTOR_ENV, "").strip().lower() or EXECUTORS[0]
    if value not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV} must be one of {EXECUTORS}, got {value!r}")
    return value


def make_executor(name: str) -> Executor:
    """A new executor by name (see :data:`EXECUTORS`)."""
    if name == "single":
        return SingleThreadedExecutor()
    from rclpy.experimental.events_executor import EventsExecutor

    return EventsExecutor()


def spin(executor: Executor, hooks: ProcessHooks, stop: threading.Event) -> None:
    """Spin until the context shuts down, ``stop`` is set or ``hooks.exit_code()`` is not None.

    A ``spin_once`` loop for both executors: the events executor's own ``spin()`` delivers no
    callback with these wheels, and its ``spin_until_future_complete`` is not woken by a
    future completed from another thread (the tuner's worker); every event, or every
    :data:`SPIN_PERIOD` s, the three conditions are looked at."""
    while rclpy.ok() and not stop.is_set() and hooks.exit_code() is None:
        executor.spin_once(timeout_sec=SPIN_PERIOD)


def run_node(program: NodeProgram, args: Sequence[str] | None = None) -> int:
    """Initialise rclpy (``args``: the command line, default ``sys.argv``), construct the node,
    spin (:func:`spin`), finish, close and destroy it; returns the exit code: 0 after SIGINT /
    SIGTERM, the node's :meth:`~ProcessHooks.exit_code`, or 1 on a start-up configuration
    error (an unknown ``QUAD_MPC_EXECUTOR`` included)."""
    log = (lambda text: get_logger(program.name).fatal(text)) if program.fatal else \
        (lambda text: get_logger(program.name).error(text))
    try:
        kind = program.executor or executor_name()
    except ValueError as exc:
        log(f"invalid configuration: {exc}")
        return 1
    stop = threading.Event()
    rclpy.init(args=None if args is None else list(args), signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in STOP_SIGNALS}
    executor, node = make_executor(kind), None
    try:
        try:
            node = program.factory()
        except program.startup_errors as exc:
            log(program.error_line(exc))
            return 1
        try:
            return _spin_node(executor, node, stop)
        except program.run_errors as exc:
            log(program.error_line(exc))
            return 1
    finally:
        if node is not None:
            _dispose(executor, node)
        executor.shutdown()
        try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _spin_node(executor: Executor, node: Node, stop: threading.Event) -> int:
    """Add, start and spin ``node``; its exit code (0 when stopped or shut down)."""
    hooks = node if isinstance(node, ProcessHooks) else ProcessHooks()
    executor.add_node(node)
    try:
        hooks.start()
        spin(executor, hooks, stop)
        hooks.finish(lambda timeout: executor.spin_once(timeout_sec=timeout))
    except (KeyboardInterrupt, ExternalShutdownException):  # a signal before the handlers were set
        pass
    except RuntimeError:
        # rclpy can fail to take a message that arrives while a signal shuts the context down
        # ("Unable to convert call argument ...", a known shutdown race under load): a clean
        # stop if the context goes down within a second, a real error otherwise
        deadline = time.monotonic() + 1.0
        while rclpy.ok() and time.monotonic() < deadline:
            time.sleep(0.01)
        if rclpy.ok():
            raise
    return hooks.exit_code() or 0


def flush_publishers(node: Node, timeout_s: float = FLUSH_TIMEOUT) -> bool:
    """Wait, ``timeout_s`` s at most in all, until the reliable readers of ``node``'s
    publishers acknowledged every sample (best-effort publishers: at once). A writer destroyed
    before that takes its last samples with it: a recorder in another process, slowed by load,
    missed the plant's last odometry. True when all were acknowledged; raises nothing."""
    deadline = time.monotonic() + timeout_s
    for pub in list(node.publishers):
        left = deadline - time.monotonic()
        try:
            if left <= 0.0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                return False
        except Exception:  # a context already shut down, a destroyed publisher: nothing to wait for
            continue
    return True


def _dispose(executor: Executor, node: Node) -> None:
    """Flush the publishers (:func:`flush_publishers`), close (:meth:`ProcessHooks.close`),
    remove from the executor and destroy ``node``."""
    flush_publishers(node)
    if isinstance(node, ProcessHooks):
        node.close()
    executor.remove_node(node)
    node.destroy_node()


def try_shutdown() -> None:
    """Shut the default context down unless it already is. rclpy's ``try_shutdown`` checks and
    then shuts down; a shutdown in between (another thread, a signal handler) makes it raise
    RCLError "rcl_shutdown already called", which is a clean stop, not a failure. Any other
    error propagates."""
    try:
        rclpy.try_shutdown()
    except RuntimeError:  # RCLError
        if rclpy.ok():
            raise


def exit_logger(node: Node, name: str) -> RcutilsLogger:
    """The node's logger while its context lives, else a console-only logger (the node logger
    would try to publish on /rosout and fail after the shutdown)."""
    if node.context.ok():
        return node.get_logger()
    return get_logger(f"{name}.exit")


def run_main(program: NodeProgram, args: Sequence[str] | None, usage: str | None, executable: str,
             extra: str = "") -> int:
    """A node executable's ``main``: the usage for ``--help`` (exit 0, no ROS), else
    :func:`run_node`."""
    if print_help_if_requested(args, usage, executable, extra):
        return 0
    return run_node(program, args)

