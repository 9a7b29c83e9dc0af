# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Thin rclpy adapters: parameters, messages, timers, services -> core and mcap_io calls."""
