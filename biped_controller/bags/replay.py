"""Replay core: read a bag's messages in log-time order and hand them out on the recorded timing
(as ``ros2 bag play`` does). No rclpy here: the replay node supplies the publish functions.

:class:`Player` drives ``publish(topic, data)`` (raw CDR bytes) and, when asked,
``publish_clock(t_ns)`` (the bag's log time of the message about to be published); the timing is
``wall(t) = wall_start + (t - t_start) / rate`` with ``t_start = first log time + start_offset``.
:func:`replay_qos` gives a topic's playback QoS from its ``offered_qos_profiles``.
The node is :mod:`biped_controller.nodes.replay_node`.
"""
from __future__ import annotations

import threading
import time
from typing import Callable, Dict, Iterable, Iterator, List, NamedTuple, Optional, Sequence, Tuple

from mcap.reader import make_reader

from biped_planner import checks

from .files import bag_file
from .writer import parse_qos_yaml


class TopicSpec(NamedTuple):
    """A topic of a bag: name, type, the QoS its publishers offered, message count."""
    name: str
    type: str
    offered_qos_profiles: List[Dict]
    message_count: int


class PlaybackQos(NamedTuple):
    """How a topic is played: reliability, durability and depth of its publisher."""
    reliable: bool
    transient_local: bool
    depth: int


def read_topics(bag) -> Dict[str, TopicSpec]:
    """Topics of a finished bag (from the MCAP summary). Raises ValueError for an unfinished
    file (no summary): run ``biped bag recover`` on it first."""
    path = bag_file(bag)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None:
        raise ValueError(f"{path} has no summary (recorder killed?): recover it first")
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out: Dict[str, TopicSpec] = {}
    for cid, ch in summary.channels.items():
        schema = summary.schemas.get(ch.schema_id)
        out[ch.topic] = TopicSpec(ch.topic, schema.name if schema else "",
                                  parse_qos_yaml(ch.metadata.get("offered_qos_profiles", "")),
                                  int(counts.get(cid, 0)))
    return out


def replay_qos(profiles: Sequence[Dict], default_depth: int = 1000) -> PlaybackQos:
    """Playback QoS from the recorded offers (rosbag2's adapt_offer_to_recorded_offers):
    the offers' reliability and durability if they all agree, else reliable + volatile.
    Depth: the recorded one for transient_local (late joiners get what the original offered,
    at least 1), ``default_depth`` for volatile topics (a deep queue loses nothing in bursts)."""
    if not profiles:
        return PlaybackQos(True, False, default_depth)
    rel = {p.get("reliability") for p in profiles}
    dur = {p.get("durability") for p in profiles}
    if len(rel) == 1 and len(dur) == 1:
        reliable = rel.pop() != "best_effort"
        latched = dur.pop() == "transient_local"
    else:
        reliable, latched = True, False
    if latched:
        depth = max([int(p.get("depth", 0)) for p in profiles] + [1])
        return PlaybackQos(reliable, True, depth)
    return PlaybackQos(reliable, False, default_depth)


def iter_messages(bag, topics: Optional[Iterable[str]] = None,
                  start_time: Optional[int] = None) -> Iterator[Tuple[str, int, bytes]]:
    """(topic, log_time_ns, data) in log-time order (ties: file order)."""
    path = bag_file(bag)
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(
                topics=list(topics) if topics is not None else None, starting_at=start_time,
                log_time_order=True):
            yield channel.topic, message.log_time, message.data


class Player:
    """Plays a bag's messages on their recorded timing. ``run`` blocks until done or stopped."""

    def __init__(self, bag, rate: float = 1.0, loop: bool = False, start_offset_s: float = 0.0,
                 topics: Optional[Iterable[str]] = None, clock: bool = False):
        rate = checks.number("rate", rate, gt=0)
        start_offset_s = checks.number("start_offset_s", start_offset_s, ge=0)
        self.path = bag_file(bag)
        self.topics = read_topics(self.path)
        wanted = list(self.topics) if not topics else [t for t in topics if t in self.topics]
        if topics:
            missing = [t for t in topics if t not in self.topics]
            if missing:
                raise ValueError(f"topics: not in the bag: {', '.join(missing)}")
        # with clock=True the bag's own /clock would fight the played one
        self.play_topics = [t for t in wanted if not (clock and t == "/clock")]
        self.rate = float(rate)
        self.loop = bool(loop)
        self.start_offset_ns = int(round(start_offset_s * 1e9))
        self.clock = bool(clock)
        self.stop_event = threading.Event()
        self.published: Dict[str, int] = {t: 0 for t in self.play_topics}
        self.loops_done = 0
        self.clock_published = 0                        # /clock messages handed out
        # system time (ns) of each loop's schedule origin: a message of log time t is due at
        # origin + (t - bag start - start offset) / rate; lets a reader measure the lateness
        self.origins_ns: List[int] = []
        self.position_ns: Optional[int] = None          # log time of the last message played
        with open(self.path, "rb") as f:
            stats = make_reader(f).get_summary().statistics
        self.bag_start_ns = int(stats.message_start_time) if stats and stats.message_count else 0
        self.bag_end_ns = int(stats.message_end_time) if stats and stats.message_count else 0

    def stop(self) -> None:
        """End :meth:`run` (from another thread) before the next message."""
        self.stop_event.set()

    def progress(self) -> str:
        """One line: how far into the bag the playback is."""
        total_s = (self.bag_end_ns - self.bag_start_ns) / 1e9
        at_s = 0.0 if self.position_ns is None else (self.position_ns - self.bag_start_ns) / 1e9
        loop = f", loop {self.loops_done + 1}" if self.loop else ""
        return (f"played {at_s:.1f} s of {total_s:.1f} s "
                f"({100.0 * at_s / total_s if total_s > 0 else 100.0:.0f} %)"
                f"{loop}, {sum(self.published.values())} messages")

    def _wait_until(self, target: float, now: Callable[[], float],
                    sleep: Callable[[float], bool]) -> bool:
        """Sleep until ``target`` on the ``now`` clock; False if stopped meanwhile."""
        while True:
            dt = target - now()
            if dt <= 0:
                return not self.stop_event.is_set()
            if sleep(min(dt, 0.1)):
                return False

    def run(self, publish: Callable[[str, bytes], None],
            publish_clock: Optional[Callable[[int], None]] = None,
            now: Callable[[], float] = time.monotonic,
            sleep: Optional[Callable[[float], bool]] = None) -> Dict[str, int]:
        """Publish every message; returns the count per topic (over all loops).

        ``now`` (seconds) and ``sleep(dt) -> stopped`` are the clock; the defaults are the monotonic
        clock and a wait on the stop event (tests pass a virtual clock).
        """
        sleep = self.stop_event.wait if sleep is None else sleep
        t_start = self.bag_start_ns + self.start_offset_ns
        while not self.stop_event.is_set():
            wall0 = now()
            self.origins_ns.append(time.time_ns())
            last_clock = None
            n = 0
            for topic, t, data in iter_messages(self.path, self.play_topics, start_time=t_start):
                if not self._wait_until(wall0 + (t - t_start) / 1e9 / self.rate, now, sleep):
                    return dict(self.published)
                if self.clock and publish_clock is not None and t != last_clock:
                    publish_clock(t)
                    self.clock_published += 1
                    last_clock = t
                publish(topic, data)
                self.position_ns = t
                self.published[topic] += 1
                n += 1
            self.loops_done += 1
            if not self.loop or n == 0:
                break
        return dict(self.published)
