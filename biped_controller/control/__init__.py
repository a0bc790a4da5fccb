"""The controller's cores (pure: no rclpy): the law (:mod:`.law`), the plan re-expressed in a
measured phase (:mod:`.reference`) and the adjustment of the gait parameters
(:mod:`.gait_adjust`)."""
