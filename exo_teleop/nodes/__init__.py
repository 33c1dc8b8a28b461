"""Thin rclpy nodes: parameters, message conversion, calls into core."""
