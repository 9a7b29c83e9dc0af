# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""A Dask cluster for tests: scheduler and workers as separate processes on 127.0.0.1.

Started with ``python -m distributed.cli.dask_scheduler`` / ``dask_worker`` (port 0, no
dashboard, ``--no-nanny`` so a worker's pid is the worker itself), with this worktree on
PYTHONPATH. :meth:`DaskCluster.close` ends every process it started.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT = 60.0  # s (a loaded shared machine)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(
        os.pathsep) if p])
    env["OPENBLAS_NUM_THREADS"] = "1"
    return env


def _wait_for(predicate, what: str, timeout: float = START_TIMEOUT):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise TimeoutError(f"{what} not ready after {timeout} s")


class DaskCluster:
    """Scheduler + ``n_workers`` single-threaded workers; ``tls``: (ca, cert, key) paths."""

    def __init__(self, tmp: Path, n_workers: int = 2, tls: tuple[Path, Path, Path] | None = None,
                 worker_preload: Path | None = None) -> None:
        self.tmp, self.tls = Path(tmp), tls
        self.tmp.mkdir(parents=True, exist_ok=True)
        self.procs: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []
        sched_file = self.tmp / "scheduler.json"
        args = ["--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                "--scheduler-file", str(sched_file)]
        self.scheduler = self._start("distributed.cli.dask_scheduler", args + self._tls_args(),
                                     "scheduler")
        self.address = _wait_for(lambda: self._address(sched_file), "scheduler")
        for i in range(n_workers):
            self.add_worker(i, worker_preload)
        self.wait_for_workers(n_workers)

    def _tls_args(self) -> list[str]:
        if self.tls is None:
            return []
        ca, cert, key = self.tls
        return ["--protocol", "tls", "--tls-ca-file", str(ca), "--tls-cert", str(cert),
                "--tls-key", str(key)]

    def _start(self, module: str, args: list[str], name: str) -> subprocess.Popen:
        with open(self.tmp / f"{name}.log", "wb") as log:  # the child keeps its own handle
            proc = subprocess.Popen([sys.executable, "-m", module, *args], env=_env(), stdout=log,
                                    stderr=subprocess.STDOUT, cwd=self.tmp)
        self.procs.append(proc)
        return proc

    @staticmethod
    def _address(path: Path) -> str | None:
        try:
            return json.loads(path.read_text())["address"]
        except (OSError, ValueError, KeyError):
            return None

    def add_worker(self, i: int, preload: Path | None = None) -> subprocess.Popen:
        args = [self.address, "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1",
                "--no-dashboard", "--name", f"w{i}", "--local-directory", str(self.tmp / f"w{i}")]
        if preload is not None:
            args += ["--preload", str(preload)]
        proc = self._start("distributed.cli.dask_worker", args + self._tls_args()[2:], f"w{i}")
        self.workers.append(proc)
        return proc

    def _client(self):
        from distributed import Client, Security

        security = None
        if self.tls is not None:
            ca, cert, key = self.tls
            security = Security(tls_ca_file=str(ca), tls_client_cert=str(cert),
                                tls_client_key=str(key), require_encryption=True)
        return Client(self.address, timeout=START_TIMEOUT, security=security)

    def wait_for_workers(self, n: int) -> None:
        client = self._client()
        try:
            client.wait_for_workers(n, timeout=START_TIMEOUT)
        finally:
            client.close()

    def kill_worker(self, i: int = 0) -> None:
        """SIGKILL worker i (no clean-up, like a crash)."""
        self.workers[i].send_signal(signal.SIGKILL)
        self.workers[i].wait(timeout=30)

    def close(self) -> None:
        for proc in reversed(self.procs):
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=15)


def make_certificates(tmp: Path) -> tuple[Path, Path, Path]:
    """A test CA and one certificate for 127.0.0.1 signed by it (openssl CLI): (ca, cert, key)."""
    tmp = Path(tmp)
    ca_key, ca, key, csr, cert = (tmp / n for n in ("ca.key", "ca.pem", "key.pem", "req.csr",
                                                   "cert.pem"))
    ext = tmp / "ext.cnf"
    ext.write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\n")

    def run(*args: str) -> None:
        subprocess.run(["openssl", *args], check=True, capture_output=True, timeout=60)

    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes")
    run("req", "-x509", *ec, "-keyout", str(ca_key), "-out", str(ca),
        "-days", "2", "-subj", "/CN=quad-mpc test CA")
    run("req", *ec, "-keyout", str(key), "-out", str(csr),
        "-subj", "/CN=127.0.0.1")
    run("x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key),
        "-CAcreateserial", "-out", str(cert), "-days", "2", "-extfile", str(ext))
    return ca, cert, key
