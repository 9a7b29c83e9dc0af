# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""List the longest functions (lines from ``def`` to the last line of the body) in Python files.

Usage: ``python tools/longest_functions.py [--top N] [PATH ...]`` (default: ``quad_mpc_ros``).
Prints ``lines  file:line  qualified.name``, longest first. Used for issue 14's "short functions"
(aim under about 60 lines).
"""

from __future__ import annotations

import argparse
import ast
import pathlib
from collections.abc import Iterator


def functions(path: pathlib.Path) -> Iterator[tuple[int, str, int, str]]:
    """Yield (length in lines, file, first line, qualified name) for every function in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))

    def visit(node: ast.AST, prefix: str) -> Iterator[tuple[int, str, int, str]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                name = f"{prefix}{child.name}"
                first = min([child.lineno] + [d.lineno for d in child.decorator_list])
                yield (child.end_lineno or child.lineno) - first + 1, str(path), child.lineno, name
                yield from visit(child, name + ".")
            elif isinstance(child, ast.ClassDef):
                yield from visit(child, f"{prefix}{child.name}.")

    yield from visit(tree, "")


def main(argv: list[str] | None = None) -> int:
    """Print the ``--top`` longest functions under the given paths; returns the exit status 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", default=["quad_mpc_ros"])
    parser.add_argument("--top", type=int, default=20)
    args = parser.parse_args(argv)
    files: list[pathlib.Path] = []
    for p in map(pathlib.Path, args.paths):
        files.extend(sorted(p.rglob("*.py")) if p.is_dir() else [p])
    rows = sorted((row for f in files for row in functions(f)), reverse=True)
    for length, file, line, name in rows[: args.top]:
        print(f"{length:5d}  {file}:{line}  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
