# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""ROS-free core numerics of quad_mpc_ros (numpy, scipy, osqp). Nothing here imports rclpy."""
