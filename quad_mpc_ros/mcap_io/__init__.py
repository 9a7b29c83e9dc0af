"""MCAP logging in the rosbag2 conventions: definitions, writer, reader, recovery.

ROS-free (no rclpy import at module level): ``quad-mpc report`` and ``quad-mpc mcap`` use it
without a ROS installation; the recorder and replay nodes wrap it.
"""
