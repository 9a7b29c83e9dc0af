# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Imported first by conftest.py: the test process runs with the programs' BLAS default
(:func:`quad_mpc_ros.entry_points.single_thread_blas`), set before numpy is imported, and the
node processes the tests start inherit it."""
from quad_mpc_ros.entry_points import single_thread_blas

single_thread_blas()
