"""What every node shell shares: QoS profiles and the ``main`` of a node executable."""
from __future__ import annotations

import sys

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

#: Latched topics (the plan in force, the robot description): late joiners get the last one.
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Reliable, volatile, depth 10: requests, answers, the lockstep state and commands.
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def run_node(node_class, args=None) -> None:
    """Entry point of a node executable: init, spin until Ctrl-C / SIGINT, clean shutdown."""
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def counted_publisher(node, counts, msg_type, topic: str, qos):
    """A publisher that counts what it sends in ``counts[topic]`` (the publishing side's
    message counts, which a bag can be checked against)."""
    pub = node.create_publisher(msg_type, topic, qos)
    send = pub.publish

    def publish(msg):
        counts[topic] += 1
        send(msg)

    pub.publish = publish
    return pub
