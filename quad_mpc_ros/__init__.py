# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""quad_mpc_ros: learned-weight dual-mode MPC guidance for a quadcopter (ROS 2 Jazzy).

``quad_mpc_ros.core`` is the ROS-free numerics; ``quad_mpc_ros.nodes`` are the rclpy adapters.
Importing the package has no side effect; the programs' process set-up (single-threaded BLAS)
is an explicit call of their entry points (``quad_mpc_ros.entry_points``).
"""


def __getattr__(name: str) -> str:
    """``quad_mpc_ros.__version__``, read lazily from package.xml (see ``version.py``)."""
    if name == "__version__":
        from .version import package_version

        return package_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

