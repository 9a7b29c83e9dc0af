#!/usr/bin/env python3
# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Print requirement files with some pins replaced by those of a constraints file.

Usage: tools/override_pins.py CONSTRAINTS REQUIREMENTS... > combined.txt

Every ``name==version`` line of REQUIREMENTS whose project is pinned in CONSTRAINTS is printed
with the constraint's pin instead; constraint pins for projects no requirement names are added
at the end (they are dependencies of the others, e.g. numpy). `make test-noble` uses it, so
requirements.txt keeps the current pins as the default and constraints-noble.txt holds only
the versions that differ on Ubuntu Noble. pip itself cannot do this: a constraint that
contradicts a pinned requirement is a resolution error.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

_PIN = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s#;]+)")


def canonical(name: str) -> str:
    """PEP 503 normalised project name (``PyYAML`` and ``pyyaml`` are one project)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def read_pins(path: Path) -> dict[str, str]:
    """``{canonical name: 'Name==version'}`` for every pinned line of ``path``."""
    pins = {}
    for line in path.read_text().splitlines():
        match = _PIN.match(line)
        if match:
            pins[canonical(match.group(1))] = f"{match.group(1)}=={match.group(2)}"
    return pins


def combine(constraints: Path, requirements: list[Path]) -> list[str]:
    """Requirement lines (comments dropped) with the constrained pins substituted."""
    overrides = read_pins(constraints)
    used, out = set(), []
    for path in requirements:
        for line in path.read_text().splitlines():
            stripped = line.split("#", 1)[0].strip()
            if not stripped:
                continue
            match = _PIN.match(stripped)
            key = canonical(match.group(1)) if match else None
            if key in overrides:
                out.append(overrides[key])
                used.add(key)
            else:
                out.append(stripped)
    out.extend(pin for key, pin in overrides.items() if key not in used)
    return out


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    print("\n".join(combine(Path(argv[0]), [Path(p) for p in argv[1:]])))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
