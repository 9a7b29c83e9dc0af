# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""tools/install_ros_layout.sh and the `ros2 run` stand-in: the layout `ros2 run` expects."""
import os
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
NODES = ("plant_node", "mpc_node", "tuner_node", "recorder_node", "replay_node")


def _fake_prefix(tmp_path: Path) -> Path:
    prefix = tmp_path / "venv"
    (prefix / "bin").mkdir(parents=True)
    for exe in NODES:
        script = prefix / "bin" / exe
        script.write_text(f'#!/bin/sh\necho "{exe} $*"\n')
        script.chmod(0o755)
    return prefix


def test_layout_links_executables_and_shim_runs_them(tmp_path):
    prefix = _fake_prefix(tmp_path)
    rel = os.path.relpath(prefix, tmp_path)
    subprocess.run(["sh", str(REPO / "tools" / "install_ros_layout.sh"), rel], cwd=tmp_path,
                   check=True, capture_output=True)
    for exe in NODES:
        link = prefix / "lib" / "quad_mpc_ros" / exe
        assert link.is_symlink() and os.path.isabs(os.readlink(link)) and link.exists()
    assert (prefix / "share/ament_index/resource_index/packages/quad_mpc_ros").is_file()
    assert (prefix / "share/quad_mpc_ros/config/mpc.yaml").is_file()
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    out = subprocess.run([str(prefix / "bin" / "ros2"), "run", "quad_mpc_ros", "mpc_node", "-x"],
                         env=env, capture_output=True, text=True, cwd="/")
    assert out.returncode == 0 and out.stdout.strip() == "mpc_node -x"
    bad = subprocess.run([str(prefix / "bin" / "ros2"), "run", "quad_mpc_ros", "nope"],
                         env=env, capture_output=True, text=True)
    assert bad.returncode == 1 and "no executable 'nope'" in bad.stderr
    usage = subprocess.run([str(prefix / "bin" / "ros2"), "topic", "list"], capture_output=True,
                           text=True)
    assert usage.returncode == 2 and "usage" in usage.stderr
