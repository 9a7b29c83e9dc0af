#!/usr/bin/env python3
# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Put an SPDX licence line and a copyright line at the top of every source file.

    # SPDX-License-Identifier: Apache-2.0
    # Copyright 2026 The quad_mpc_ros Authors

Source files: ``*.py``, ``*.sh`` and every executable text file with a shebang (``.ci/run``,
``tools/ros2``), as git lists them (tracked and untracked-but-not-ignored), or, outside a git
checkout (a colcon workspace copy), every such file under the repository minus build and
virtualenv folders. The lines go after a shebang line when there is one. Idempotent: a file
that already names an SPDX licence in its first lines is left as it is.

Usage: tools/add_spdx_headers.py [--check] [ROOT]
  --check   change nothing; list the files without the line and exit 1 if there are any
test/test_spdx.py uses ``source_files`` and ``has_spdx`` from here.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

LICENSE_ID = "Apache-2.0"
SPDX_LINE = f"# SPDX-License-Identifier: {LICENSE_ID}"
COPYRIGHT_LINE = "# Copyright 2026 The quad_mpc_ros Authors"
# how far down an existing SPDX line still counts (shebang, encoding line, a blank)
HEAD_LINES = 5
SKIP_DIRS = {".git", "build", "install", "log", "runs", "__pycache__", ".pytest_cache",
             ".mypy_cache", ".ruff_cache"}
REPO = Path(__file__).resolve().parent.parent


def _skipped_dir(name: str) -> bool:
    return name in SKIP_DIRS or name.startswith(".venv") or name.endswith(".egg-info")


def _candidate_paths(root: Path) -> list[Path]:
    """Files git would commit under ``root``; every file outside skipped folders otherwise."""
    try:
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=root,
                             capture_output=True, check=True).stdout.decode().strip()
        # a copy of the checkout inside another repository's ignored folder (the colcon
        # workspace of `make test-colcon`) is not that repository's: walk it instead
        if Path(top).resolve() != Path(root).resolve():
            raise subprocess.CalledProcessError(1, "git rev-parse")
        out = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=root, capture_output=True, check=True,
        ).stdout.decode()
        return [root / p for p in out.split("\0") if p]
    except (OSError, subprocess.CalledProcessError):
        found = []
        for folder, dirs, files in os.walk(root):
            dirs[:] = [d for d in dirs if not _skipped_dir(d)]
            found.extend(Path(folder) / f for f in files)
        return found


def _has_shebang(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            return fh.read(2) == b"#!"
    except OSError:
        return False


def is_source_file(path: Path) -> bool:
    """``*.py``, ``*.sh``, or an executable file that starts with a shebang."""
    if not path.is_file() or path.is_symlink():
        return False
    if path.suffix in (".py", ".sh"):
        return True
    return os.access(path, os.X_OK) and _has_shebang(path)


def source_files(root: Path = REPO) -> list[Path]:
    """Every source file of the repository at ``root``, sorted."""
    return sorted(p for p in _candidate_paths(root) if is_source_file(p))


def has_spdx(text: str) -> bool:
    """True when one of the first HEAD_LINES lines is an SPDX licence comment line (a line
    that merely mentions it, e.g. in a docstring, does not count)."""
    return any(line.startswith("# SPDX-License-Identifier:")
               for line in text.splitlines()[:HEAD_LINES])


def with_header(text: str) -> str:
    """``text`` with the SPDX and copyright lines after its shebang line (if any)."""
    if has_spdx(text):
        return text
    header = f"{SPDX_LINE}\n{COPYRIGHT_LINE}\n"
    if text.startswith("#!"):
        first, _, rest = text.partition("\n")
        return f"{first}\n{header}{rest}"
    return header + text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="only list files without it")
    parser.add_argument("root", nargs="?", default=str(REPO), type=Path)
    args = parser.parse_args(argv)
    missing = []
    for path in source_files(args.root.resolve()):
        text = path.read_text(encoding="utf-8")
        if has_spdx(text):
            continue
        missing.append(path)
        if not args.check:
            path.write_text(with_header(text), encoding="utf-8")
    verb = "lack" if args.check else "got"
    for path in missing:
        print(path.relative_to(args.root.resolve()))
    print(f"add_spdx_headers: {len(missing)} file(s) {verb} the SPDX line", file=sys.stderr)
    return 1 if args.check and missing else 0


if __name__ == "__main__":
    sys.exit(main())
