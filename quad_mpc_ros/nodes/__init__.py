"""Thin rclpy adapters: parameters, messages, timers, services -> core and mcap_io calls."""
