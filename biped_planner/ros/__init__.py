"""The ROS glue both packages share: QoS profiles (:mod:`.qos`), the node lifecycle
(:mod:`.runtime`), conversions between the cores' types and the messages (:mod:`.messages`),
message classes by type name (:mod:`.interfaces`) and the robot's markers (:mod:`.markers`).
Nothing is imported here, so that importing :mod:`.messages` does not import rclpy."""
