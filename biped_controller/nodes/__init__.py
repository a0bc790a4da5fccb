"""The lower level's ROS 2 node shells around the pure cores (one node per file)."""
