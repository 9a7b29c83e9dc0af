# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Shared helpers for tests that run ROS 2 nodes (rclpy in-process and node subprocesses).

Every test gets its own isolated ROS graph:

- a ``ROS_DOMAIN_ID`` claimed with an exclusive lock file (``claim_domain_id``), so tests in
  parallel processes — other pytest runs on the same machine included — never share a domain;
  ids stay within 1..101, the range Fast DDS supports;
- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, so nothing leaves the machine;
- the package's Fast DDS profile, config/fastdds.xml (``FASTRTPS_DEFAULT_PROFILES_FILE``,
  unless one is set already; the nodes' own default too) with 30 initial participant
  announcements 0.1 s apart (instead of 5) and a 0.5 s periodic announcement (instead of
  3 s): with the defaults, a process starting next to another was found at random after
  0.4 s or only at the next periodic announcement, 3.3 s later; and
  a 0.1 s writer heartbeat (instead of 3 s), so ``wait_for_all_acked`` returns promptly;
  and service servers that wait up to 5 s (instead of 0.1 s) for the client's response reader
  to be matched before they answer. Discovery runs in each process: a client sees the server
  (``service_is_ready``) when *it* has matched both of the server's endpoints, while the
  server may not have matched the client's response reader yet (a lost discovery datagram is
  repaired at Fast DDS's 1 s discovery heartbeat); rmw_fastrtps then drops the answer after
  the reliability ``max_blocking_time`` of the "service" writer profile, printing "failed to
  send response (timeout): client will not receive response", and the call never completes;
- ``AMENT_PREFIX_PATH`` covering the virtualenv (PyPI wheels), see ``quad_mpc_ros.ros_env``.

Every test that uses the ``ros`` fixture (or the module-scoped ``ros_module``) is marked ``ros``
automatically (:func:`uses_ros`, applied in conftest.py).

Typical use (the ``ros`` fixture gives a :class:`RosTestEnv`)::

    from ros_helpers import ros  # noqa: F401  (pytest fixture)

    def test_something(ros, tmp_path):
        rec = ros.start_node("recorder_node", params={"output": str(tmp_path / "a.mcap")})
        node = ros.node("probe")                        # in-process rclpy node, same domain
        pub = node.create_publisher(String, "/chatter", 10)
        ros.spin_until(lambda: pub.get_subscription_count() >= 1, timeout=15,
                       what="recorder subscribed to /chatter")
        ...
        assert rec.stop() == 0                          # SIGINT, wait, exit code
        print(rec.output())                             # its stdout+stderr, for messages

Rules the helpers follow (and tests should too): wait on conditions with timeouts
(:func:`wait_for`, :meth:`RosTestEnv.spin_until`), never fixed sleeps; every process started is
stopped at teardown (SIGINT, then SIGTERM, then SIGKILL, each with a timeout); the in-process
rclpy context is private to the test and has no signal handlers.
"""
from __future__ import annotations

import fcntl
import itertools
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any
from collections.abc import Callable, Iterator, Mapping, Sequence

import pytest

from quad_mpc_ros.entry_points import default_fastdds_profile
from quad_mpc_ros.suite import param_literal as _param_literal

DOMAIN_MIN, DOMAIN_MAX = 1, 101
LOCK_DIR = Path(tempfile.gettempdir()) / "quad_mpc_ros_ros_domains"
_counter = itertools.count()


def set_fastdds_profile(env) -> None:
    """Point ``env`` (a dict or ``os.environ``) at the package's ``config/fastdds.xml`` unless
    it names a profile (the nodes' own default, quad_mpc_ros.entry_points)."""
    default_fastdds_profile(env)


def ament_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Copy of ``base`` (default ``os.environ``) with ``AMENT_PREFIX_PATH`` covering the venv."""
    env = dict(os.environ if base is None else base)
    share = Path(sys.prefix) / "share" / "ament_index"
    parts = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if share.is_dir() and sys.prefix not in parts:
        parts.append(sys.prefix)
        env["AMENT_PREFIX_PATH"] = os.pathsep.join(parts)
    return env


class DomainClaim:
    """An exclusively held ``ROS_DOMAIN_ID``; :meth:`release` (or GC of the process) frees it."""

    def __init__(self, domain_id: int, handle: Any) -> None:
        self.domain_id = domain_id
        self._handle = handle

    def fileno(self) -> int:
        """The lock file's descriptor: node processes inherit it (:class:`NodeProcess`), so a
        node that outlives its test (the pytest process killed) keeps the id claimed, and no
        later test shares a graph with it. ValueError once released."""
        if self._handle is None:
            raise ValueError(f"domain id {self.domain_id} was released")
        return self._handle.fileno()

    def release(self) -> None:
        """Give the id back (idempotent): the handle is closed, not unlocked, so the flock
        lasts while a node process still holds the inherited descriptor."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None


def claim_domain_id() -> DomainClaim:
    """Claim a free domain id in 1..101, starting from one derived from pid and a counter.

    Uses ``flock`` on ``<tmp>/quad_mpc_ros_ros_domains/<id>.lock``: the lock dies with the
    process, so a crashed test never leaks an id. RuntimeError if all ids are taken.
    """
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    span = DOMAIN_MAX - DOMAIN_MIN + 1
    start = (os.getpid() * 7 + next(_counter) * 13) % span
    for k in range(span):
        domain_id = DOMAIN_MIN + (start + k) % span
        # held open by the DomainClaim: the flock lasts as long as the handle
        handle = open(LOCK_DIR / f"{domain_id}.lock", "a+")  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return DomainClaim(domain_id, handle)
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..101")


def wait_for(
    predicate: Callable[[], Any],
    timeout: float,
    what: str = "condition",
    interval: float = 0.02,
    on_timeout: Callable[[], str] | None = None,
) -> Any:
    """Poll ``predicate`` until it returns a truthy value (returned) or ``timeout`` s pass.

    On timeout raises AssertionError naming ``what``, plus ``on_timeout()``'s text (e.g. a
    node's output) if given.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            extra = f"\n{on_timeout()}" if on_timeout else ""
            raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}{extra}")
        time.sleep(interval)


def node_command(executable: str) -> list[str]:
    """Command line that runs a package executable (``recorder_node``, ``plant_node``...).

    Prefers the installed console script (``<venv>/bin`` or ``<venv>/lib/quad_mpc_ros``),
    else ``python -m quad_mpc_ros.nodes.<executable>``.
    """
    for folder in (Path(sys.prefix) / "bin", Path(sys.prefix) / "lib" / "quad_mpc_ros"):
        script = folder / executable
        if script.is_file() and os.access(script, os.X_OK):
            return [sys.executable, str(script)]
    found = shutil.which(executable)
    if found:
        return [sys.executable, found]
    return [sys.executable, "-m", f"quad_mpc_ros.nodes.{executable}"]


class NodeProcess:
    """A node started as a subprocess; its stdout+stderr go to ``log_path``."""

    def __init__(self, argv: Sequence[str], env: Mapping[str, str], log_path: Path, cwd: Path | None,
                 pass_fds: Sequence[int] = ()) -> None:
        self.argv = list(argv)
        self.log_path = log_path
        self._log = open(log_path, "wb")  # noqa: SIM115 (closed by stop(), after the process)
        self.proc = subprocess.Popen(
            self.argv, env=dict(env), stdout=self._log, stderr=subprocess.STDOUT, cwd=cwd,
            stdin=subprocess.DEVNULL, pass_fds=tuple(pass_fds),
        )

    @property
    def pid(self) -> int:
        """Process id."""
        return self.proc.pid

    def running(self) -> bool:
        """True while the process has not exited."""
        return self.proc.poll() is None

    def output(self) -> str:
        """Everything the process printed so far (stdout and stderr interleaved)."""
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait_output(self, text: str, timeout: float = 15.0) -> None:
        """Wait until ``text`` appears in the output (AssertionError with the output if not)."""
        def seen() -> bool:
            exited = not self.running()
            if text in self.output():
                return True
            if exited:
                raise AssertionError(
                    f"{self.argv} exited ({self.proc.returncode}) without printing {text!r}\n"
                    f"{self.output()}"
                )
            return False

        wait_for(seen, timeout, what=f"{text!r} in the output of {self.argv}", on_timeout=self.output)

    def send_signal(self, sig: int) -> None:
        """Send ``sig`` if still running."""
        if self.running():
            self.proc.send_signal(sig)

    def wait(self, timeout: float = 15.0) -> int:
        """Wait for exit, return the exit code; AssertionError with output on timeout."""
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(
                f"{self.argv} did not exit within {timeout} s\n{self.output()}"
            ) from None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """Send ``sig`` (default SIGINT) and wait for exit; returns the exit code."""
        self.send_signal(sig)
        return self.wait(timeout)

    def kill(self) -> None:
        """Stop without a chance to clean up (SIGKILL), and reap."""
        if self.running():
            self.proc.kill()
        self.proc.wait(timeout=10)

    def terminate(self) -> None:
        """Teardown: SIGINT, then SIGTERM, then SIGKILL, 5 s each; closes the log."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if not self.running():
                break
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                continue
        self._log.close()


class RosTestEnv:
    """One test's isolated ROS graph: domain, env for subprocesses, in-process rclpy context.

    ``workdir``: where node logs go and the default cwd of subprocesses.
    """

    def __init__(self, workdir: Path) -> None:
        self.workdir = Path(workdir)
        self._claim = claim_domain_id()
        self.domain_id = self._claim.domain_id
        self.env = ament_env()
        self.env.update(
            ROS_DOMAIN_ID=str(self.domain_id),
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            PYTHONUNBUFFERED="1",
            RCUTILS_COLORIZED_OUTPUT="0",
        )
        self.env.pop("ROS_LOCALHOST_ONLY", None)
        set_fastdds_profile(self.env)
        self.processes: list[NodeProcess] = []
        self._context = None
        self._executor = None
        self._nodes: list[Any] = []

    # -- subprocesses -------------------------------------------------------------------
    def inherited_fds(self) -> tuple[int, ...]:
        """Descriptors a node process of this test inherits: the domain's lock
        (:meth:`DomainClaim.fileno`)."""
        return (self._claim.fileno(),)

    def start_node(
        self,
        executable: str,
        *args: str,
        params: Mapping[str, Any] | None = None,
        params_file: str | os.PathLike[str] | None = None,
        ros_args: Sequence[str] = (),
        cwd: str | os.PathLike[str] | None = None,
        name: str | None = None,
    ) -> NodeProcess:
        """Start a package executable in this test's domain.

        ``args``: plain arguments before ``--ros-args``; ``params``: ``-p name:=value`` each;
        ``params_file``: ``--params-file``; ``ros_args``: more ROS arguments (``-r a:=b``).
        Stopped automatically at teardown. The in-process context (a DDS participant) is
        created first if it does not exist yet: a participant that appears after the node
        has sent its initial announcements (~0.5 s) is only discovered at the next periodic
        one (~3 s later with Fast DDS).
        """
        self._ensure_context()
        argv = node_command(executable) + list(args)
        extra: list[str] = []
        for key, value in (params or {}).items():
            extra += ["-p", f"{key}:={_param_literal(value)}"]
        if params_file is not None:
            extra += ["--params-file", str(params_file)]
        extra += list(ros_args)
        if extra:
            argv += ["--ros-args", *extra]
        label = name or executable
        log_path = self.workdir / f"{label}-{len(self.processes)}.log"
        proc = NodeProcess(argv, self.env, log_path, Path(cwd) if cwd else self.workdir,
                           pass_fds=self.inherited_fds())
        self.processes.append(proc)
        return proc

    def run(self, argv: Sequence[str], timeout: float = 30.0, **kwargs: Any) -> subprocess.CompletedProcess:
        """Run a command to completion in this domain's env; captures text output."""
        return subprocess.run(
            list(argv), env=self.env, capture_output=True, text=True, timeout=timeout,
            cwd=kwargs.pop("cwd", self.workdir), stdin=subprocess.DEVNULL, **kwargs,
        )

    # -- in-process rclpy ---------------------------------------------------------------
    def _ensure_context(self) -> None:
        if self._context is not None:
            return
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        set_fastdds_profile(os.environ)
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        self._context = rclpy.Context()
        rclpy.init(
            context=self._context, domain_id=self.domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self._executor = SingleThreadedExecutor(context=self._context)

    def node(self, name: str, node_class: type | None = None, **kwargs: Any):
        """A new in-process node in this domain, added to :attr:`executor`: an
        ``rclpy.node.Node``, or ``node_class(name, context=..., **kwargs)`` (e.g. a LifecycleNode)."""
        self._ensure_context()
        from rclpy.node import Node

        node = (node_class or Node)(name, context=self._context, **kwargs)
        self._nodes.append(node)
        self._executor.add_node(node)
        return node

    @property
    def executor(self):
        """The in-process executor (created with the first :meth:`node`)."""
        self._ensure_context()
        return self._executor

    def spin_for(self, seconds: float) -> None:
        """Spin the in-process nodes for ``seconds`` (for collecting, not for waiting)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self._executor.spin_once(timeout_sec=min(0.05, max(deadline - time.monotonic(), 0.0)))

    def spin_until(
        self,
        predicate: Callable[[], Any],
        timeout: float,
        what: str = "condition",
        on_timeout: Callable[[], str] | None = None,
    ) -> Any:
        """Spin the in-process nodes until ``predicate()`` is truthy; AssertionError on timeout."""
        self._ensure_context()
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() >= deadline:
                extra = f"\n{on_timeout()}" if on_timeout else ""
                raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}{extra}")
            self._executor.spin_once(timeout_sec=0.02)

    # -- teardown -----------------------------------------------------------------------
    def close(self) -> None:
        """Stop every process, destroy in-process nodes, shut the context down, free the id."""
        for proc in self.processes:
            proc.terminate()
        if self._context is not None:
            for node in self._nodes:
                self._executor.remove_node(node)
                node.destroy_node()
            self._executor.shutdown()
            self._context.try_shutdown()
            self._context = None
        self._claim.release()


@pytest.fixture
def ros(tmp_path: Path) -> Iterator[RosTestEnv]:
    """Isolated :class:`RosTestEnv` for one test (logs under ``tmp_path``)."""
    env = RosTestEnv(tmp_path)
    try:
        yield env
    finally:
        env.close()


@pytest.fixture(scope="module")
def ros_module(tmp_path_factory: pytest.TempPathFactory,
               request: pytest.FixtureRequest) -> Iterator[RosTestEnv]:
    """One isolated :class:`RosTestEnv` shared by the tests of a module (nodes started once, in
    a module-scoped fixture of the test module that depends on this one)."""
    env = RosTestEnv(Path(tmp_path_factory.mktemp(request.module.__name__.rsplit(".", 1)[-1])))
    try:
        yield env
    finally:
        env.close()


#: Fixtures that give a ROS graph: a test using one (directly or through another fixture) gets
#: the ``ros`` mark (conftest.py), so ``-m ros`` / ``-m "not ros"`` select it correctly.
ROS_FIXTURES = frozenset({"ros", "ros_module"})


def uses_ros(item: pytest.Item) -> bool:
    """True if the collected test ``item`` depends on a :data:`ROS_FIXTURES` fixture."""
    return bool(ROS_FIXTURES.intersection(getattr(item, "fixturenames", ())))
