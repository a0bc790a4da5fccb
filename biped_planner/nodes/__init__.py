"""Thin ROS 2 node shells around the planner core (the only modules here importing rclpy)."""
