"""Publishes the robot's URDF on ``/robot_description`` (std_msgs/String, transient_local).

Parameters: ``urdf`` (``biped`` = the two-legged robot, ``chain`` = the single-support
chain of the model) and ``robot`` (a shipped robot's name or a robot YAML; default table1).
Run: ``ros2 run biped_locomotion description_node`` or ``biped node description``.
"""
from __future__ import annotations

from rclpy.node import Node
from std_msgs.msg import String

from biped_planner import checks
from biped_planner.model.params import DEFAULT_ROBOT, load_robot
from biped_planner.model.urdf import biped_urdf, chain_urdf
from biped_planner.ros.qos import LATCHED
from biped_planner.ros.runtime import run_node


class DescriptionNode(Node):
    """Publishes the robot's URDF on /robot_description (see the module docstring)."""
    def __init__(self, **kwargs):
        super().__init__("robot_description", **kwargs)
        which = self.declare_parameter("urdf", "biped").value
        params = load_robot(self.declare_parameter("robot", DEFAULT_ROBOT).value)
        checks.one_of("urdf", which, ("biped", "chain"))
        text = biped_urdf(params) if which == "biped" else chain_urdf(params)
        self.publisher = self.create_publisher(String, "/robot_description", LATCHED)
        self.publisher.publish(String(data=text))
        self.get_logger().info(f"published /robot_description ({which}, {len(text)} bytes)")


def main(args=None) -> int:
    """Executable ``description_node``."""
    return run_node(DescriptionNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
