# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Every source file carries the SPDX licence line (tools/add_spdx_headers.py puts it there)."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _tool():
    spec = importlib.util.spec_from_file_location("add_spdx_headers",
                                                  REPO / "tools" / "add_spdx_headers.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPO / "tools" / "add_spdx_headers.py"), *args],
                          capture_output=True, text=True)


def test_every_source_file_has_the_spdx_line():
    tool = _tool()
    files = tool.source_files(REPO)
    names = {p.relative_to(REPO).as_posix() for p in files}
    # the selection is not empty or partial: Python, shell and shebang-only executables
    assert {"setup.py", "quad_mpc_ros/cli.py", "tools/ros2", ".ci/run"} <= names
    missing = [p.relative_to(REPO).as_posix() for p in files
               if not tool.has_spdx(p.read_text(encoding="utf-8"))]
    assert not missing, (f"{len(missing)} of {len(files)} source files have no SPDX line (run "
                         f"tools/add_spdx_headers.py), e.g. {missing[:5]}")


def test_header_goes_after_the_shebang_and_is_idempotent(tmp_path):
    tool = _tool()
    (tmp_path / "a.py").write_text('"""Doc."""\nx = 1\n')
    script = tmp_path / "run"
    script.write_text("#!/bin/sh\necho hi\n")
    script.chmod(0o755)
    (tmp_path / "notes.txt").write_text("plain text\n")
    mention = tmp_path / "b.py"  # names the line in its docstring: still gets the header
    mention.write_text('"""Adds\n    # SPDX-License-Identifier: X\n"""\n')
    (tmp_path / ".venv" / "lib").mkdir(parents=True)
    (tmp_path / ".venv" / "lib" / "site.py").write_text("x = 1\n")
    assert [p.name for p in tool.source_files(tmp_path)] == ["a.py", "b.py", "run"]
    before = _run("--check", str(tmp_path))
    assert before.returncode == 1 and before.stdout.split() == ["a.py", "b.py", "run"]
    assert script.read_text() == "#!/bin/sh\necho hi\n"  # --check changes nothing
    for _ in range(2):  # the second run changes nothing
        assert _run(str(tmp_path)).returncode == 0
        assert (tmp_path / "a.py").read_text() == (
            f"{tool.SPDX_LINE}\n{tool.COPYRIGHT_LINE}\n" '"""Doc."""\nx = 1\n')
        assert script.read_text() == f"#!/bin/sh\n{tool.SPDX_LINE}\n{tool.COPYRIGHT_LINE}\necho hi\n"
    assert mention.read_text().startswith(f"{tool.SPDX_LINE}\n{tool.COPYRIGHT_LINE}\n")
    assert (tmp_path / "notes.txt").read_text() == "plain text\n"
    assert (tmp_path / ".venv" / "lib" / "site.py").read_text() == "x = 1\n"
    assert _run("--check", str(tmp_path)).returncode == 0
