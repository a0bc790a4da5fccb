"""The lower level and the tools around the walk (see ``docs/architecture.md``).

- :mod:`.control`   the control law, the plan in phase, gait-parameter adjustment (pure)
- :mod:`.sim`       the simulated robot (pure)
- :mod:`.bags`      rosbag2 MCAP bags: write, recover, replay timing (pure, no rclpy)
- :mod:`.analysis`  figures and a report of a recorded walk (pure, no rclpy)
- :mod:`.nodes`     thin ROS 2 node shells around control, sim and bags
- :mod:`.app`       the ``biped`` command line, the demo, the closed loop, benchmarks
"""
