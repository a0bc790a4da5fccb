"""The planner's ROS 2 node shells (one node per file)."""
