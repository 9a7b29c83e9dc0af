# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The README's recipes as data: fenced code blocks of a section, commands split like a shell.

Tests run the README's commands as written (a recipe that is "tested as written"):
:func:`code_blocks` gives the fenced blocks of one ``## section``, :func:`commands` a bash
block's commands (comments dropped, ``\\`` continuations joined, ``shlex`` split).
"""
from __future__ import annotations

import re
import shlex
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def section(heading: str, text: str | None = None) -> str:
    """The text of the README section ``## heading`` (up to the next ``## ``); ValueError."""
    text = README.read_text() if text is None else text
    m = re.search(rf"^## {re.escape(heading)}\n(.*?)(?=^## |\Z)", text, re.MULTILINE | re.DOTALL)
    if m is None:
        raise ValueError(f"README has no section '## {heading}'")
    return m.group(1)


def code_blocks(heading: str, language: str = "bash", text: str | None = None) -> list[str]:
    """The fenced ``language`` blocks of section ``heading``, in order."""
    return [body for lang, body in _FENCE.findall(section(heading, text)) if lang == language]


def commands(block: str) -> list[list[str]]:
    """A bash block's commands as argv lists (comments dropped, continuations joined)."""
    joined = block.replace("\\\n", " ")
    return [shlex.split(line, comments=True) for line in joined.splitlines()
            if shlex.split(line, comments=True)]
