# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``quad-mpc mcap``: inspect and repair MCAP logs (no ROS needed).

- ``quad-mpc mcap info FILE``: profile, completeness, time span, and per topic the type,
  message count and RIHS01 type hash.
- ``quad-mpc mcap recover IN OUT``: rewrite a log cut short by a crash (recorder killed:
  no summary/footer) into a complete file with every complete chunk; see
  :mod:`quad_mpc_ros.mcap_io.recover`.
"""
from __future__ import annotations

import argparse


def register(subparsers) -> None:
    """Add the ``mcap`` command and its ``info`` / ``recover`` subcommands."""
    p = subparsers.add_parser("mcap", help="inspect or recover MCAP logs")
    sub = p.add_subparsers(dest="mcap_command", metavar="ACTION")
    sub.required = True
    info = sub.add_parser("info", help="list the topics, types and message counts of a log")
    info.add_argument("file", help="MCAP file")
    info.add_argument(
        "--allow-truncated", action="store_true", help="list the readable part of a truncated log"
    )
    info.set_defaults(func=run_info)
    rec = sub.add_parser("recover", help="rewrite a truncated log into a valid one")
    rec.add_argument("input", help="truncated MCAP file")
    rec.add_argument("output", help="new MCAP file to write")
    rec.set_defaults(func=run_recover)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fallback when no action was chosen (argparse normally requires one): usage error."""
    print("quad-mpc mcap: choose an action: info or recover")
    return 2


def run_info(args: argparse.Namespace) -> int:
    """Print a summary of ``args.file``; returns 0."""
    from ..mcap_io.reader import LogReader

    reader = LogReader(args.file, allow_truncated=args.allow_truncated)
    span = (reader.end_time - reader.start_time) / 1e9 if reader.message_count else 0.0
    state = "complete" if reader.complete else f"TRUNCATED ({reader.status.problem})"
    print(f"file:     {args.file}")
    print(f"profile:  {reader.profile or '(none)'}  [{state}]")
    print(f"messages: {reader.message_count} over {span:.3f} s")
    topics = reader.topics
    width = max((len(t) for t in topics), default=5)
    for name, t in topics.items():
        print(f"  {name:<{width}}  {t.message_count:>8}  {t.type_name}  {t.type_hash or '-'}")
    return 0


def run_recover(args: argparse.Namespace) -> int:
    """Recover ``args.input`` into ``args.output``; returns 0."""
    from ..mcap_io.recover import recover

    report = recover(args.input, args.output)
    if report.input_complete:
        print(f"{args.input} was complete; rewrote {report.messages} messages to {args.output}")
    else:
        print(
            f"recovered {report.messages} messages on {report.channels} topics from the first "
            f"{report.salvaged_bytes} of {report.input_size} bytes of {args.input} "
            f"({report.problem}) into {args.output}"
        )
    return 0
