# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The console scripts' entry points: process set-up that a library import must not do.

Importing ``quad_mpc_ros`` changes nothing in the process (no environment variable, no global
state). What the programs want is done here, explicitly, by each entry point before the real
``main`` (and with it numpy) is imported:

- **BLAS threading.** The matrices of this package are small (at most 360 x 120): OpenBLAS's
  thread pool makes their products several times slower, much more so on a loaded machine
  (bench: episode 3.3x, MPC set-up 7.9x). :func:`single_thread_blas` sets
  ``OPENBLAS_NUM_THREADS=1`` unless the user chose a value (``setdefault``); it takes effect only
  in a process that has not imported numpy yet, and is inherited by the processes it starts.
- **Fast DDS profile.** :func:`default_fastdds_profile` points ``FASTRTPS_DEFAULT_PROFILES_FILE``
  (Fast DDS 2.x) and ``FASTDDS_DEFAULT_PROFILES_FILE`` (3.x) at the package's
  ``config/fastdds.xml`` unless the user set either: service servers then wait up to 5 s, not
  0.1 s, for a new client's response reader, so an answer to a call made right after discovery
  is not dropped (the file explains it). Read when the process creates its first participant.

``setup.py`` points the ``quad-mpc`` command and the node executables (``ros2 run quad_mpc_ros
<exe>``) at the functions below; :func:`quad_mpc_ros.suite.child_env` applies the same defaults to
the nodes bring-up starts as ``python -m``. A library user who wants them calls
:func:`single_thread_blas` before importing numpy and :func:`default_fastdds_profile` before
``rclpy.init`` (or exports the variables).
"""
from __future__ import annotations

import importlib
import os
from collections.abc import MutableMapping

BLAS_THREADS_VARIABLE = "OPENBLAS_NUM_THREADS"
DEFAULT_BLAS_THREADS = "1"  # measured: see the module docstring
#: The variables Fast DDS reads its XML profile from: 2.x (ROS 2 Jazzy's), 3.x.
FASTDDS_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
FASTDDS_PROFILE_FILE = "fastdds.xml"  # in the package's config/


def single_thread_blas(environ: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Set ``OPENBLAS_NUM_THREADS=1`` in ``environ`` (default ``os.environ``) unless it is set
    already; returns ``environ``. Raises nothing."""
    env = os.environ if environ is None else environ
    env.setdefault(BLAS_THREADS_VARIABLE, DEFAULT_BLAS_THREADS)
    return env


def default_fastdds_profile(environ: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Point :data:`FASTDDS_PROFILE_VARIABLES` in ``environ`` (default ``os.environ``) at the
    package's ``config/fastdds.xml`` unless either is set; returns ``environ``. Raises nothing
    (an install without the config files leaves the variables unset)."""
    from .resources import config_path

    env = os.environ if environ is None else environ
    if any(env.get(name) for name in FASTDDS_PROFILE_VARIABLES):
        return env
    try:
        path = str(config_path(FASTDDS_PROFILE_FILE))
    except FileNotFoundError:
        return env
    for name in FASTDDS_PROFILE_VARIABLES:
        env[name] = path
    return env


def _run(module: str) -> int:
    """The process set-up above, then ``module.main()`` (its exit status)."""
    single_thread_blas()
    default_fastdds_profile()
    return importlib.import_module(module).main()


def quad_mpc() -> int:
    """``quad-mpc``: :func:`quad_mpc_ros.cli.main`."""
    return _run("quad_mpc_ros.cli")


def plant_node() -> int:
    """``plant_node``: :func:`quad_mpc_ros.nodes.plant_node.main`."""
    return _run("quad_mpc_ros.nodes.plant_node")


def mpc_node() -> int:
    """``mpc_node``: :func:`quad_mpc_ros.nodes.mpc_node.main`."""
    return _run("quad_mpc_ros.nodes.mpc_node")


def tuner_node() -> int:
    """``tuner_node``: :func:`quad_mpc_ros.nodes.tuner_node.main`."""
    return _run("quad_mpc_ros.nodes.tuner_node")


def recorder_node() -> int:
    """``recorder_node``: :func:`quad_mpc_ros.nodes.recorder_node.main`."""
    return _run("quad_mpc_ros.nodes.recorder_node")


def replay_node() -> int:
    """``replay_node``: :func:`quad_mpc_ros.nodes.replay_node.main`."""
    return _run("quad_mpc_ros.nodes.replay_node")


def mavlink_bridge() -> int:
    """``mavlink_bridge``: :func:`quad_mpc_ros.nodes.mavlink_bridge.main`."""
    return _run("quad_mpc_ros.nodes.mavlink_bridge")


def px4_bridge() -> int:
    """``px4_bridge``: :func:`quad_mpc_ros.nodes.px4_bridge.main`."""
    return _run("quad_mpc_ros.nodes.px4_bridge")
