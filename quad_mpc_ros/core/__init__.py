"""ROS-free core numerics of quad_mpc_ros (numpy, scipy, osqp). Nothing here imports rclpy."""
