# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``quad-mpc figures``: rebuild the figures of ``docs/`` and their numbers (``make figures``).

Example::

    quad-mpc figures --out docs/figures            # the committed figures (a few minutes)
    quad-mpc figures --out /tmp/figs --quick        # the same files on small budgets (tests)

What is flown and written: :mod:`quad_mpc_ros.figures` (PNGs and ``figures.json``).
"""
from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    """Add the ``figures`` subcommand."""
    p = subparsers.add_parser(
        "figures", help="rebuild the documentation figures and figures.json",
        description="Fly the paper scenario, the wind and circle examples, a robustness suite "
        "and the tuner comparison offline; write the PNGs of docs/ and figures.json.",
    )
    p.add_argument("--out", required=True, help="output directory (docs/figures)")
    p.add_argument("--quick", action="store_true",
                   help="small budgets and suites: the same files, in seconds")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Build the figures; prints the files written."""
    from ..figures import FIGURE_FILES, SUMMARY_FILE, build_figures

    def progress(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr, flush=True)

    build_figures(args.out, quick=args.quick, progress=progress)
    for name in (*FIGURE_FILES, SUMMARY_FILE):
        print(f"{args.out}/{name}")
    return 0
