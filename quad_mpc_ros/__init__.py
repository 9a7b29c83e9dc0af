"""quad_mpc_ros: learned-weight dual-mode MPC guidance for a quadcopter (ROS 2 Jazzy).

``quad_mpc_ros.core`` is the ROS-free numerics; ``quad_mpc_ros.nodes`` are the rclpy adapters.
"""

import os


def __getattr__(name: str) -> str:
    """``quad_mpc_ros.__version__``, read lazily from package.xml (see ``version.py``)."""
    if name == "__version__":
        from .version import package_version

        return package_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# The matrices here are small (at most 360 x 120): OpenBLAS's thread pool makes their products
# several times slower, much more so on a loaded machine (bench: episode 3.3x, MPC set-up 7.9x).
# Single-threaded BLAS unless the user chose otherwise; effective only when this package is
# imported before numpy (console scripts and nodes do; a notebook can export it first).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
