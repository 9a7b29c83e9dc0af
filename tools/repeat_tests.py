# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Run a pytest selection several times in a row, optionally with the other cores kept busy.

The flake check: ``python tools/repeat_tests.py --runs 20 --burn 1 -m "ros and not slow"``
runs the ROS-process tests 20 times with one CPU burner (a process spinning at 100 % of a core,
as a loaded machine's other work would), and ``python tools/repeat_tests.py --runs 5`` the
default suite 5 times. Each run's output goes to ``--log-dir`` (``run-NN.txt``); one line per
run and a summary are printed. Stops at the first failing run unless ``--keep-going``; exit
status 1 if any run failed.
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUMMARY = re.compile(r"([0-9]+ (?:passed|failed|error).*) in ([0-9.]+)s")


def _burn(stop: multiprocessing.Event) -> None:
    """Keep one core busy until ``stop`` is set (checked every ~10 ms)."""
    x = 0
    while not stop.is_set():
        for _ in range(100_000):
            x += 1


def _pytest_argv(markers: str | None, extra: list[str]) -> list[str]:
    argv = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
    return argv + (["-m", markers] if markers else []) + extra


def run_once(argv: list[str], log: Path) -> tuple[bool, str, float]:
    """One pytest run; (passed, its summary line, wall s). The output goes to ``log``."""
    t0 = time.monotonic()
    with log.open("w") as out:
        code = subprocess.call(argv, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
    wall = time.monotonic() - t0
    lines = [m.group(1) for m in map(SUMMARY.search, log.read_text().splitlines()[-5:]) if m]
    return code == 0, (lines[-1] if lines else f"exit {code}"), wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--burn", type=int, default=0, help="CPU burner processes beside the tests")
    ap.add_argument("-m", dest="markers", default=None, help="pytest marker expression")
    ap.add_argument("--log-dir", type=Path, default=ROOT / "runs" / "repeat_tests")
    ap.add_argument("--keep-going", action="store_true", help="run all, even after a failure")
    args, extra = ap.parse_known_args(argv)
    args.log_dir.mkdir(parents=True, exist_ok=True)
    stop = multiprocessing.Event()
    burners = [multiprocessing.Process(target=_burn, args=(stop,), daemon=True) for _ in range(args.burn)]
    for b in burners:
        b.start()
    failed = 0
    try:
        for i in range(1, args.runs + 1):
            ok, summary, wall = run_once(_pytest_argv(args.markers, extra), args.log_dir / f"run-{i:02d}.txt")
            verdict, load = "ok" if ok else "FAILED", os.getloadavg()[0]
            print(f"run {i}/{args.runs}: {verdict}: {summary} ({wall:.0f} s, load {load:.1f})", flush=True)
            failed += not ok
            if failed and not args.keep_going:
                break
    finally:
        stop.set()
        for b in burners:
            b.join(timeout=5)
    print(f"{i - failed} of {i} runs passed ({args.burn} CPU burner(s), -m {args.markers!r}); "
          f"logs in {args.log_dir}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
