# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Subcommands of ``quad-mpc``: one module each, with ``register(subparsers)``."""
