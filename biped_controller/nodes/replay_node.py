"""replay_node: plays a bag back into the graph (thin shell around
:class:`biped_controller.bags.replay.Player`), as ``ros2 bag play`` does.

Raw CDR bytes are republished on the recorded timing (scaled by ``rate``), one publisher per
topic with the recorded QoS (reliability and durability of the offered_qos_profiles; recorded
depth for transient_local topics, ``queue_depth`` for volatile ones). With ``clock`` the node
publishes rosgraph_msgs/Clock on /clock with the bag's log time of each message before it (the
bag's own /clock, if any, is then not played). Playback runs on a thread of its own; the node
exits when it is done (unless ``loop``).

Parameters
  bag                   bag folder or .mcap file (required)
  rate                  playback speed factor (default 1.0)
  loop                  start again at the end (default False)
  start_offset_s        skip this much of the bag's beginning (default 0)
  topics                string array: play only these (default: all)
  clock                 publish /clock from the bag's log times (default False)
  delay_s               wait this long before playing (default 0)
  wait_for_subscribers  wait (up to wait_timeout_s) until every topic (and /clock) has this many
                        subscribers before playing (default 0: don't wait)
  wait_timeout_s        default 10
  queue_depth           depth of the volatile publishers (default 1000)
  progress_period_s     log how far it is every this many seconds (wall; default 5, 0: never)
"""
from __future__ import annotations

import sys
import threading
import time
from typing import Dict, Optional, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ..bags.replay import Player, replay_qos
from .recorder_node import message_class


def publisher_qos(profiles, default_depth: int) -> QoSProfile:
    q = replay_qos(profiles, default_depth)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(1, q.depth),
        reliability=ReliabilityPolicy.RELIABLE if q.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if q.transient_local else DurabilityPolicy.VOLATILE)


class ReplayNode(Node):
    def __init__(self, node_name: str = "replay", **kwargs):
        super().__init__(node_name, **kwargs)
        dp = lambda name, default: self.declare_parameter(name, default).value
        bag = dp("bag", "")
        if not bag:
            raise ValueError("bag: parameter required (a bag folder or .mcap file)")
        topics = [t for t in (self.declare_parameter("topics", Parameter.Type.STRING_ARRAY).value or []) if t]
        self.player = Player(bag, rate=float(dp("rate", 1.0)), loop=bool(dp("loop", False)),
                             start_offset_s=float(dp("start_offset_s", 0.0)), topics=topics or None,
                             clock=bool(dp("clock", False)))
        self._delay_s = float(dp("delay_s", 0.0))
        self._wait_subs = int(dp("wait_for_subscribers", 0))
        self._wait_timeout_s = float(dp("wait_timeout_s", 10.0))
        depth = int(dp("queue_depth", 1000))
        progress_period_s = float(dp("progress_period_s", 5.0))
        if progress_period_s > 0:
            self.create_timer(progress_period_s, self._log_progress, clock=rclpy.clock.Clock())

        self.publishers_by_topic = {}
        for topic in self.player.play_topics:
            spec = self.player.topics[topic]
            cls = message_class(spec.type)
            if cls is None:
                raise ValueError(f"topic {topic}: message type {spec.type} does not import")
            self.publishers_by_topic[topic] = self.create_publisher(
                cls, topic, publisher_qos(spec.offered_qos_profiles, depth))
        self._clock_pub = (self.create_publisher(Clock, "/clock", QoSProfile(depth=max(1, depth)))
                           if self.player.clock else None)
        self.done = threading.Event()
        self.error: Optional[BaseException] = None
        self.started_at: Optional[float] = None
        self._thread = threading.Thread(target=self._play, name="replay", daemon=True)
        self._thread.start()

    def _ready(self) -> bool:
        pubs = list(self.publishers_by_topic.values())
        if self._clock_pub is not None:
            pubs.append(self._clock_pub)
        return all(p.get_subscription_count() >= self._wait_subs for p in pubs)

    def _play(self) -> None:
        try:
            if self._wait_subs > 0:
                deadline = time.monotonic() + self._wait_timeout_s
                while not self._ready() and time.monotonic() < deadline:
                    if self.player.stop_event.wait(0.02):
                        return
                if not self._ready():
                    self.get_logger().warning("not every topic has its subscribers: playing anyway")
            if self._delay_s > 0 and self.player.stop_event.wait(self._delay_s):
                return
            publish_by_topic = {t: p.publish for t, p in self.publishers_by_topic.items()}
            clock_pub = self._clock_pub

            def publish(topic: str, data: bytes) -> None:
                publish_by_topic[topic](data)

            def publish_clock(t_ns: int) -> None:
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
                clock_pub.publish(msg)

            self.started_at = time.time()
            self.player.run(publish, publish_clock if clock_pub is not None else None)
        except BaseException as exc:  # reported by result(); the node must not die silently
            self.error = exc
            self.get_logger().error(f"replay failed: {exc}")
        finally:
            self.done.set()

    def _log_progress(self) -> None:
        if self.started_at is not None and not self.done.is_set():
            self.get_logger().info(self.player.progress())

    def stop(self) -> None:
        self.player.stop()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)

    def result(self) -> Dict:
        return {"published": dict(self.player.published), "loops": self.player.loops_done,
                "bag": str(self.player.path), "error": repr(self.error) if self.error else None,
                "origins_ns": list(self.player.origins_ns), "bag_start_ns": self.player.bag_start_ns,
                "start_offset_ns": self.player.start_offset_ns, "rate": self.player.rate}

    def destroy_node(self):
        self.stop()
        return super().destroy_node()


def _overrides(bag, rate, loop, start_offset_s, topics, clock, delay_s, wait_for_subscribers,
               wait_timeout_s):
    out = [Parameter("bag", value=str(bag)), Parameter("rate", value=float(rate)),
           Parameter("loop", value=bool(loop)), Parameter("start_offset_s", value=float(start_offset_s)),
           Parameter("clock", value=bool(clock)), Parameter("delay_s", value=float(delay_s)),
           Parameter("wait_for_subscribers", value=int(wait_for_subscribers)),
           Parameter("wait_timeout_s", value=float(wait_timeout_s))]
    if topics:
        out.append(Parameter("topics", value=[str(t) for t in topics]))
    return out


def replay(bag, rate: float = 1.0, loop: bool = False, start_offset_s: float = 0.0,
           topics: Optional[Sequence[str]] = None, clock: bool = False, *, context=None,
           delay_s: float = 0.0, wait_for_subscribers: int = 0, wait_timeout_s: float = 10.0,
           timeout_s: Optional[float] = None, node_name: str = "replay") -> Dict:
    """Play ``bag`` into the graph as a node; returns when playback ends (or after ``timeout_s``,
    or on shutdown / Ctrl-C). ``context``: an initialised rclpy context (default: a new one on
    ``$ROS_DOMAIN_ID``). Returns ``{"published": {topic: n}, "loops", "bag", "error", "origins_ns",
    "bag_start_ns", "start_offset_ns", "rate"}`` (the schedule: see ``Player.origins_ns``)."""
    own = context is None
    ctx = context
    if own:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, args=[])
    node = None
    try:
        node = ReplayNode(node_name, context=ctx, parameter_overrides=_overrides(
            bag, rate, loop, start_offset_s, topics, clock, delay_s, wait_for_subscribers,
            wait_timeout_s))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        t_end = None if timeout_s is None else time.monotonic() + timeout_s
        try:
            while ctx.ok() and not node.done.is_set():
                if t_end is not None and time.monotonic() > t_end:
                    break
                ex.spin_once(timeout_sec=0.05)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        node.stop()
        ex.remove_node(node)
        return node.result()
    finally:
        if node is not None:
            node.destroy_node()
        if own and ctx.ok():
            rclpy.shutdown(context=ctx)


def cli(argv=None) -> int:
    """``biped replay BAG [--rate X] [--loop] [--start-offset S] [--topics T ...] [--clock]
    [--delay S] [--wait-for-subscribers N]``: play a bag into the graph ($ROS_DOMAIN_ID)."""
    import argparse

    ap = argparse.ArgumentParser(prog="biped replay", description="play a rosbag2 MCAP bag into the graph")
    ap.add_argument("bag", help="bag folder or .mcap file")
    ap.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    ap.add_argument("--loop", action="store_true")
    ap.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S seconds")
    ap.add_argument("--topics", nargs="+", default=None, help="play only these topics")
    ap.add_argument("--clock", action="store_true", help="publish /clock from the bag's log times")
    ap.add_argument("--delay", type=float, default=0.0, metavar="S", help="wait before playing")
    ap.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                    help="wait (10 s at most) until every topic has N subscribers")
    a = ap.parse_args(argv)
    try:
        res = replay(a.bag, rate=a.rate, loop=a.loop, start_offset_s=a.start_offset, topics=a.topics,
                     clock=a.clock, delay_s=a.delay, wait_for_subscribers=a.wait_for_subscribers)
    except (ValueError, OSError) as exc:
        sys.stderr.write(f"biped replay: error: {exc}\n")
        return 2
    if res["error"]:
        sys.stderr.write(f"biped replay: error: {res['error']}\n")
        return 1
    sys.stdout.write(f"replayed {sum(res['published'].values())} messages from {res['bag']}\n")
    for topic, n in sorted(res["published"].items()):
        sys.stdout.write(f"  {topic}: {n}\n")
    return 0


def main(args=None) -> None:
    """Executable: play the bag, exit at its end (SIGINT/SIGTERM stops early)."""
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
    try:
        node = ReplayNode()
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        while rclpy.ok() and not node.done.is_set():
            ex.spin_once(timeout_sec=0.05)
        if node.error is not None:
            sys.stderr.write(f"replay: {node.error}\n")
        else:
            sys.stderr.write(f"replay: published {sum(node.player.published.values())} messages\n")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError) as exc:                  # bad parameters: one line, exit 2
        sys.stderr.write(f"replay: error: {exc}\n")
        raise SystemExit(2)
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
