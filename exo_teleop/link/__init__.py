"""The teleoperation link across networks: Zenoh with mutual TLS, role certificates, and
end-to-end signatures (no rclpy here; nodes/teleop_link.py runs it)."""
