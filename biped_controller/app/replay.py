"""``biped replay BAG [--rate X] [--loop] [--start-offset S] [--topics T ...] [--clock]
[--delay S] [--wait-for-subscribers N]``: play a bag into the graph ($ROS_DOMAIN_ID) with the
replay node, print what was published.

The bag and the arguments are checked before any ROS node starts (:func:`preflight`): a bag
that is not there, not MCAP, unfinished, with a damaged summary or metadata.yaml, a topic not
in it, or no topic of an installed message type is one line and exit code 2 (the CLI turns
the ValueError / OSError into that); a topic whose type is not installed is skipped with a
warning.
A damaged chunk met while playing is skipped with a warning and the exit code is 1.
"""
from __future__ import annotations

import argparse
import sys

from rclpy.parameter import Parameter

from biped_controller.bags.replay import Player
from biped_controller.nodes.replay_node import ReplayNode, unknown_types
from biped_planner.checks import OneLineParser, arg_type, integer, number
from biped_planner.ros.runtime import ros_context, spin_node_until


def parser() -> argparse.ArgumentParser:
    """The command's arguments (the replay node's parameters under their CLI names)."""
    ap = OneLineParser(prog="biped replay", description="play a rosbag2 MCAP bag into the graph")
    ap.add_argument("bag", help="bag folder or .mcap file")
    ap.add_argument("--rate", type=arg_type(number, gt=0), default=1.0,
                    help="playback speed factor")
    ap.add_argument("--loop", action="store_true")
    ap.add_argument("--start-offset", type=arg_type(number, ge=0), default=0.0, metavar="S",
                    help="skip the first S seconds")
    ap.add_argument("--topics", nargs="+", default=None, help="play only these topics")
    ap.add_argument("--clock", action="store_true", help="publish /clock from the bag's log times")
    ap.add_argument("--delay", type=arg_type(number, ge=0), default=0.0, metavar="S",
                    help="wait before playing")
    ap.add_argument("--wait-for-subscribers", type=arg_type(integer, int, ge=0), default=0,
                    metavar="N", help="wait (10 s at most) until every topic has N subscribers")
    return ap


def overrides(a: argparse.Namespace) -> list[Parameter]:
    """The replay node's parameters for the parsed arguments."""
    out = [Parameter("bag", value=str(a.bag)), Parameter("rate", value=float(a.rate)),
           Parameter("loop", value=bool(a.loop)),
           Parameter("start_offset_s", value=float(a.start_offset)),
           Parameter("clock", value=bool(a.clock)), Parameter("delay_s", value=float(a.delay)),
           Parameter("wait_for_subscribers", value=int(a.wait_for_subscribers))]
    if a.topics:
        out.append(Parameter("topics", value=[str(t) for t in a.topics]))
    return out


def preflight(a: argparse.Namespace) -> Player:
    """Open the bag as the node will (summary verified, metadata.yaml read, topics and rate
    checked); raises ValueError / OSError naming the problem, also when no played topic has
    an installed type (a topic of an unknown type alone is skipped, with a warning by the
    node). No ROS here."""
    player = Player(a.bag, rate=a.rate, loop=a.loop, start_offset_s=a.start_offset,
                    topics=a.topics or None, clock=a.clock)
    unknown = unknown_types(player)
    if player.play_topics and len(unknown) == len(player.play_topics):
        raise ValueError(f"bag: no topic to play: no installed message type among "
                         f"{', '.join(sorted(set(unknown.values())))}")
    return player


def main(argv=None) -> int:
    """Play the bag until its end (or Ctrl-C); 0 when every message was played, 1 if the
    playback failed or skipped a damaged chunk. A bad bag or argument raises ValueError /
    OSError before any node starts (the CLI: exit 2)."""
    a = parser().parse_args(argv)
    preflight(a)
    with ros_context() as context:
        node = ReplayNode(context=context, parameter_overrides=overrides(a))
        spin_node_until(node, node.finished)           # destroy_node stops the playback
    if node.error is not None:
        sys.stderr.write(f"biped replay: error: {node.error}\n")
        return 1
    published = node.player.published
    sys.stdout.write(f"replayed {sum(published.values())} messages from {node.player.path}\n")
    for topic, n in sorted(published.items()):
        sys.stdout.write(f"  {topic}: {n}\n")
    skipped = node.player.skipped
    if skipped:
        for line in skipped:
            sys.stderr.write(f"biped replay: warning: {line}\n")
        sys.stderr.write(f"biped replay: warning: {len(skipped)} damaged chunk(s) skipped, "
                         f"{node.player.skipped_messages} messages not played: the bag is "
                         f"damaged (`biped bag check {a.bag}`)\n")
        return 1
    return 0
