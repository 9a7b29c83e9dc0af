# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""ROS environment fix-ups for running from a plain virtualenv (PyPI ``ros-jazzy-*`` wheels).

The wheels install the ament resource index and the interface files (``.msg``, ``.idl``,
``.json``) under ``<sys.prefix>/share``, but a virtualenv does not set ``AMENT_PREFIX_PATH``,
so ``ament_index_python`` cannot find them. Call :func:`ensure_ament_prefix_path` before
anything that looks packages up through the ament index (message definitions for MCAP,
``get_package_share_directory``). It is harmless on a sourced ROS installation.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Mapping, MutableMapping
from pathlib import Path

AMENT_PREFIX_PATH = "AMENT_PREFIX_PATH"


def ament_prefixes(environ: Mapping[str, str] | None = None) -> list[str]:
    """Entries of ``AMENT_PREFIX_PATH`` in ``environ`` (default ``os.environ``), in order;
    raises nothing."""
    env = os.environ if environ is None else environ
    return [p for p in env.get(AMENT_PREFIX_PATH, "").split(os.pathsep) if p]


def ensure_ament_prefix_path(
    prefix: str | os.PathLike[str] | None = None, environ: MutableMapping[str, str] | None = None
) -> list[str]:
    """Append ``prefix`` (default ``sys.prefix``) to ``AMENT_PREFIX_PATH`` if it holds an index.

    The prefix is added only when ``<prefix>/share/ament_index`` exists and it is not listed
    already; existing entries keep precedence. ``environ`` defaults to ``os.environ`` (pass a
    copy to prepare the environment of a subprocess). Returns the resulting list of prefixes;
    raises nothing (a missing prefix directory is simply not added).
    """
    env = os.environ if environ is None else environ
    root = Path(sys.prefix if prefix is None else prefix)
    prefixes = ament_prefixes(env)
    if (root / "share" / "ament_index").is_dir() and str(root) not in prefixes:
        prefixes.append(str(root))
        env[AMENT_PREFIX_PATH] = os.pathsep.join(prefixes)
    return prefixes
