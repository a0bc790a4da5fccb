"""What every node shell shares: QoS profiles and the ``main`` of a node executable."""
from __future__ import annotations

import re
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

#: Latched topics (the plan in force, the robot description): late joiners get the last one.
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Reliable, volatile, depth 10: requests, answers, the lockstep state and commands.
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def run_node(node_class, args=None) -> None:
    """Entry point of a node executable: init, spin until Ctrl-C / SIGINT, clean shutdown.
    A bad parameter (the node's constructor raises ValueError or OSError, naming it) is one
    line on stderr and exit code 2, not a traceback."""
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
    try:
        try:
            node = node_class()
        except (ValueError, OSError) as exc:
            executable = re.sub(r"(?<!^)(?=[A-Z])", "_", node_class.__name__).lower()   # plant_node
            sys.stderr.write(f"{executable}: error: {exc}\n")
            raise SystemExit(2)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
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
