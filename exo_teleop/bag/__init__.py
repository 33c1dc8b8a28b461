"""Session bags: ros2-profile MCAP + rosbag2 metadata.yaml, written and read without rclpy."""
