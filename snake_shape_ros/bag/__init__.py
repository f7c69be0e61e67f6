"""rosbag2 MCAP files: writing (no rclpy) and reading back into run logs."""
