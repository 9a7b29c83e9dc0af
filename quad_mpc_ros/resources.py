# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Locating the package's installed files (config YAML, launch) in a ROS install or a checkout."""
from __future__ import annotations

from pathlib import Path

PACKAGE = "quad_mpc_ros"


def share_dir() -> Path:
    """The package's share directory: ament index first, else the source checkout; raises
    nothing (an ament lookup failure falls back to the checkout)."""
    try:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory(PACKAGE))
        if (path / "config").is_dir():
            return path
    except Exception:  # not installed through ament, or AMENT_PREFIX_PATH unset
        pass
    return Path(__file__).resolve().parent.parent


def config_path(name: str) -> Path:
    """Path of ``config/<name>`` (e.g. ``config_path("mpc.yaml")``); raises FileNotFoundError
    when there is no such file."""
    path = share_dir() / "config" / name
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    return path
