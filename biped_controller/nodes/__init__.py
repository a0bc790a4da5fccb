"""Thin ROS 2 node shells around the lower-level cores (the only modules here importing rclpy)."""
