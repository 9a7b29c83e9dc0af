"""quad_mpc_ros: learned-weight dual-mode MPC guidance for a quadcopter (ROS 2 Jazzy).

``quad_mpc_ros.core`` is the ROS-free numerics; ``quad_mpc_ros.nodes`` are the rclpy adapters.
"""

__version__ = "0.1.0"
