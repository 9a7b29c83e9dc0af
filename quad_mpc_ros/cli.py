# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The ``quad-mpc`` command: offline simulate / tune / compare / report / bench / bringup ...

Each subcommand lives in its own module under ``quad_mpc_ros.commands`` and exposes
``register(subparsers) -> None``, which adds its parser and sets ``func`` (``args -> int``).
Modules are discovered, so adding a command is adding a module.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from . import commands
from .core.errors import QuadMpcError


def build_parser() -> argparse.ArgumentParser:
    """Parser with every subcommand found in ``quad_mpc_ros.commands``."""
    parser = argparse.ArgumentParser(
        prog="quad-mpc", description="Learned-weight dual-mode MPC guidance for a quadcopter."
    )
    from .version import package_version

    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code (0 success, 1 failure, 2 usage error)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, OSError, QuadMpcError) as exc:
        print(f"quad-mpc {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"quad-mpc {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
