# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Node processes started together and stopped together (the library behind ``quad-mpc bringup``
and ``quad-mpc demo``).

Each node runs as ``python -m quad_mpc_ros.nodes.<node> --ros-args ...`` (:func:`node_argv`) in its
own session, gets SIGTERM if the parent dies, and is stopped by :meth:`NodeSuite.stop`: SIGINT,
then SIGTERM, then SIGKILL, each after ``stop_timeout`` s, the recorder last.
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from . import names

NODE_MODULES = {
    "plant": "quad_mpc_ros.nodes.plant_node",
    "mpc": "quad_mpc_ros.nodes.mpc_node",
    "tuner": "quad_mpc_ros.nodes.tuner_node",
    "recorder": "quad_mpc_ros.nodes.recorder_node",
    "replay": "quad_mpc_ros.nodes.replay_node",
}
NODE_NAMES = {
    "plant": names.PLANT_NODE, "mpc": names.MPC_NODE, "tuner": names.TUNER_NODE,
    "recorder": names.RECORDER_NODE, "replay": names.REPLAY_NODE,
}


def param_literal(value: Any) -> str:
    """A value as a ``-p name:=value`` literal (YAML: lists, bools, numbers, strings)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(param_literal(v) for v in value) + "]"
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return repr(value)


def node_argv(
    node: str,
    params_files: Sequence[str | os.PathLike] = (),
    overrides: Mapping[str, Any] | None = None,
    namespace: str = "",
    ros_args: Sequence[str] = (),
) -> list[str]:
    """Command line of one node process: ``python -m <module> --ros-args ...``.

    ``ros_args``: extra ROS arguments placed after the namespace remap (e.g. the per-vehicle
    clock remap of :func:`quad_mpc_ros.names.clock_remap`).
    """
    argv = [sys.executable, "-m", NODE_MODULES[node], "--ros-args"]
    if namespace.strip("/"):
        argv += ["-r", f"__ns:=/{namespace.strip('/')}"]
    argv += list(ros_args)
    for f in params_files:
        argv += ["--params-file", str(f)]
    for key, value in (overrides or {}).items():
        argv += ["-p", f"{key}:={param_literal(value)}"]
    return argv


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Child set-up: get SIGTERM when the parent dies (Linux), own session."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


@dataclass
class NodeProc:
    """One started node process."""

    name: str
    argv: list[str]
    proc: subprocess.Popen
    log: TextIO | None = None
    stop_requested: bool = False
    killed: bool = False

    @property
    def returncode(self) -> int | None:
        """Exit code, None while running (negative: killed by a signal)."""
        return self.proc.poll()


@dataclass
class NodeSuite:
    """Processes started together and stopped together (SIGINT -> SIGTERM -> SIGKILL)."""

    env: Mapping[str, str] | None = None
    log_dir: Path | None = None
    stop_timeout: float = 5.0
    nodes: list[NodeProc] = field(default_factory=list)

    def start(self, name: str, argv: list[str]) -> NodeProc:
        """Start ``argv`` as node ``name`` (output to ``log_dir/<name>.log`` or inherited)."""
        log = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            # the NodeProc owns the handle: stop() closes it after the process has ended
            log = open(self.log_dir / f"{name.replace('/', '_')}.log", "w")  # noqa: SIM115
        proc = subprocess.Popen(
            argv, env=None if self.env is None else dict(self.env), stdin=subprocess.DEVNULL,
            stdout=log, stderr=subprocess.STDOUT if log is not None else None,
            start_new_session=True, preexec_fn=_die_with_parent if sys.platform == "linux" else None,
        )
        node = NodeProc(name, argv, proc, log)
        self.nodes.append(node)
        return node

    def exited(self) -> list[NodeProc]:
        """Nodes that have exited without being asked to."""
        return [n for n in self.nodes if n.returncode is not None and not n.stop_requested]

    def stop(self) -> dict[str, int]:
        """Stop every node (SIGINT, then SIGTERM, then SIGKILL); returns name -> exit code.

        The recorder goes last, once the nodes it records have exited, so that what they
        published last is in the log too.
        """
        producers = [n for n in self.nodes if n.name != "recorder"]
        self._stop_group(producers)
        self._stop_group([n for n in self.nodes if n.name == "recorder"])
        for n in self.nodes:
            if n.returncode is None:
                n.proc.wait()
            if n.log is not None:
                n.log.close()
        return {n.name: n.proc.wait() for n in self.nodes}  # all ended: wait() is their exit code

    def _stop_group(self, nodes: list) -> None:
        """SIGINT, then SIGTERM, then SIGKILL to ``nodes``, each followed by stop_timeout s."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            running = [n for n in nodes if n.returncode is None]
            if not running:
                break
            for n in running:
                n.stop_requested = True
                n.killed = n.killed or sig == signal.SIGKILL
                with contextlib.suppress(ProcessLookupError):
                    n.proc.send_signal(sig)
            deadline = time.monotonic() + self.stop_timeout
            for n in running:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    n.proc.wait(timeout=max(0.0, deadline - time.monotonic()))


class StopFlag:
    """SIGINT / SIGTERM handlers that set a flag (restored by :meth:`restore`)."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}

    def _handle(self, signum, frame) -> None:
        self.signal = signum

    def restore(self) -> None:
        """Put the previous handlers back."""
        for s, h in self._old.items():
            signal.signal(s, h)


def child_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for node processes: ``AMENT_PREFIX_PATH`` covering this prefix, unbuffered,
    single-threaded BLAS and the package's Fast DDS profile unless set (quad_mpc_ros.entry_points:
    the nodes run as ``python -m``, not through their entry points)."""
    from .entry_points import default_fastdds_profile, single_thread_blas
    from .ros_env import ensure_ament_prefix_path

    env = dict(os.environ if base is None else base)
    ensure_ament_prefix_path(environ=env)
    env.setdefault("PYTHONUNBUFFERED", "1")
    single_thread_blas(env)
    default_fastdds_profile(env)
    return env


@dataclass
class SuiteOutcome:
    """How a supervised suite ended: ``reason`` (one line), ``failed`` (nodes that exited on
    their own, other than a tuner finishing with 0), ``codes`` (name -> exit code; negative:
    killed by that signal, by someone else or by the final SIGKILL), ``killed`` (names
    bring-up had to SIGKILL)."""

    reason: str
    failed: list[str]
    codes: dict[str, int]
    killed: list[str]

    @property
    def ok(self) -> bool:
        """Every node ran until asked to stop (or the tuner finished) and stopped with 0."""
        return not self.failed and not self.killed and all(c == 0 for c in self.codes.values())


def exit_description(code: int | None) -> str:
    """``exit code 1`` / ``killed by SIGKILL`` for a process exit code (negative: signal)."""
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def supervise(suite: NodeSuite, duration: float | None = None, finishers: Sequence[str] = ("tuner",),
              poll: float = 0.05) -> SuiteOutcome:
    """Wait until SIGINT / SIGTERM, ``duration`` wall s, or a node exiting, then stop the suite.

    A node named in ``finishers`` exiting with 0 ends the suite normally (the tuner finished)."""
    flag = StopFlag()
    failed: list[str] = []
    try:
        deadline = None if duration is None else time.monotonic() + duration
        while True:
            if flag.signal is not None:
                reason = f"signal {signal.Signals(flag.signal).name}"
                break
            if deadline is not None and time.monotonic() >= deadline:
                reason = f"duration {duration} s elapsed"
                break
            gone = suite.exited()
            if gone:
                failed = [f"{n.name} "
                          f"{exit_description(n.returncode).replace('exit code', 'exited with code')}"
                          for n in gone if not (n.name in finishers and n.returncode == 0)]
                reason = "; ".join(failed) if failed else f"{gone[0].name} finished"
                break
            time.sleep(poll)
    finally:
        codes = suite.stop()
        flag.restore()
    killed = [n.name for n in suite.nodes if n.killed]
    return SuiteOutcome(reason, failed, codes, killed)
