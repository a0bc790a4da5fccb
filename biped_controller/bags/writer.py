"""rosbag2 bags in MCAP (storage ``mcap``, metadata version 9), written with the ``mcap`` library.

No rclpy here: the recorder node feeds serialized (CDR) bytes to :class:`BagWriter`.

A bag is a folder ``<bag>/`` holding ``<bag>_0.mcap`` and ``metadata.yaml``
(``rosbag2_bagfile_information``, version 9, as rosbag2 Jazzy writes it). The MCAP file has the
``ros2`` profile, one ``ros2msg`` schema per type (the full definition, see
:mod:`.definitions`), one ``cdr`` channel per topic with the metadata ``offered_qos_profiles``
(YAML, as rosbag2 writes it) and ``topic_type_hash`` (RIHS01), chunks compressed with zstd or
lz4 (or none), CRCs, message indexes, a summary (statistics, chunk indexes, repeated schemas and
channels) and the ``rosbag2`` metadata record (``serialized_metadata``).

Crash safety: the file is written unbuffered, so everything up to the last finished chunk is on
disk (page cache) when the process dies; :meth:`BagWriter.flush` finishes the open chunk (the
recorder calls it on a timer). :func:`biped_controller.bags.recover.recover` rebuilds a finished
bag from such a file.
"""
from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Dict, Iterable, List, Mapping, NamedTuple, Optional, Sequence

import yaml
from mcap.writer import CompressionType, Writer

from biped_planner import checks
from biped_planner.fileio import write_text_atomic

from . import definitions

METADATA_VERSION = 9
STORAGE_ID = "mcap"
SERIALIZATION_FORMAT = "cdr"
ROS_DISTRO = "jazzy"
#: mcap C++ (rosbag2's) default chunk size
DEFAULT_CHUNK_SIZE = 768 * 1024
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE, "": CompressionType.NONE}
LIBRARY = "biped_controller.bags"

# rmw enum values -> the names rosbag2 (v9) writes (rmw_qos_*_policy_to_str)
HISTORY_NAMES = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY_NAMES = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown",
                     4: "best_available"}
DURABILITY_NAMES = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
                    4: "best_available"}
LIVELINESS_NAMES = {0: "system_default", 1: "automatic", 2: "manual_by_node", 3: "manual_by_topic",
                    4: "unknown", 5: "best_available"}
#: RMW_DURATION_INFINITE as {sec, nsec}
INFINITE_NS = 2**63 - 1


def _policy_name(value, names: Mapping[int, str]) -> str:
    if isinstance(value, str):
        return value.lower()
    return names.get(int(value), "unknown")


def _rmw_time(ns: int) -> Dict[str, int]:
    ns = int(ns)
    if ns < 0 or ns >= INFINITE_NS:
        ns = INFINITE_NS
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_dict(history=1, depth=0, reliability=1, durability=2, deadline_ns=INFINITE_NS,
             lifespan_ns=INFINITE_NS, liveliness=1, liveliness_lease_duration_ns=INFINITE_NS,
             avoid_ros_namespace_conventions=False) -> Dict:
    """One offered QoS profile as rosbag2 (metadata version 9) writes it.

    Policies are rmw enum values (ints, e.g. ``rclpy.qos.ReliabilityPolicy``) or their names;
    durations are nanoseconds (``2**63-1``: infinite).
    """
    return {
        "history": _policy_name(history, HISTORY_NAMES),
        "depth": int(depth),
        "reliability": _policy_name(reliability, RELIABILITY_NAMES),
        "durability": _policy_name(durability, DURABILITY_NAMES),
        "deadline": _rmw_time(deadline_ns),
        "lifespan": _rmw_time(lifespan_ns),
        "liveliness": _policy_name(liveliness, LIVELINESS_NAMES),
        "liveliness_lease_duration": _rmw_time(liveliness_lease_duration_ns),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def qos_yaml(profiles: Sequence[Mapping]) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel (a YAML sequence, block style)."""
    if not profiles:
        return ""
    return yaml.safe_dump([dict(p) for p in profiles], default_flow_style=False, sort_keys=False)


def parse_qos_yaml(text: str) -> List[Dict]:
    """Inverse of :func:`qos_yaml` (also accepts the integer policies of metadata version <= 8)."""
    if not text or not text.strip():
        return []
    items = yaml.safe_load(text) or []
    out = []
    for item in items:
        out.append(qos_dict(
            history=item.get("history", 1), depth=item.get("depth", 0),
            reliability=item.get("reliability", 1), durability=item.get("durability", 2),
            deadline_ns=_ns(item.get("deadline")), lifespan_ns=_ns(item.get("lifespan")),
            liveliness=item.get("liveliness", 1),
            liveliness_lease_duration_ns=_ns(item.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions=item.get("avoid_ros_namespace_conventions", False)))
    return out


def _ns(t) -> int:
    if not t:
        return INFINITE_NS
    sec, nsec = int(t.get("sec", 0)), int(t.get("nsec", 0))
    if (sec, nsec) in ((9223372036, 854775807), (2147483647, 4294967295), (2147483647, 2147483647)):
        return INFINITE_NS
    return sec * 1_000_000_000 + nsec


class TopicInfo(NamedTuple):
    """A topic of the bag being written (its channel id is what :meth:`BagWriter.write` takes)."""
    name: str
    type: str
    offered_qos_profiles: List[Dict]
    type_hash: str
    channel_id: int


class _DirectFile:
    """A pass-through of an unbuffered file: every write of the mcap writer goes to the OS at once
    (the mcap writer wraps raw files in a BufferedWriter, which would hold the tail of a chunk)."""

    def __init__(self, raw):
        self._raw = raw

    def write(self, data) -> int:
        view = memoryview(data)
        total = 0
        while total < len(view):
            total += self._raw.write(view[total:])
        return total

    def tell(self) -> int:
        return self._raw.tell()

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._raw.close()


def default_bag_name() -> str:
    """rosbag2's default folder name: ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


def check_new_bag_folder(bag_dir) -> Path:
    """The folder a new bag may go to: absent, or an empty folder (else FileExistsError)."""
    path = Path(bag_dir)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise FileExistsError(f"bag folder exists and is not empty: {path}")
    return path


class BagWriter:
    """Writes one rosbag2 MCAP bag. Thread-safe; :meth:`write` is the per-message hot path.

    ``bag_dir`` must not exist or be empty. ``file_stem`` names the file ``<stem>_0.mcap``
    (default: the folder's name, as rosbag2 does).
    """

    def __init__(self, bag_dir, compression: str = "zstd", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 file_stem: Optional[str] = None, custom_data: Optional[Mapping[str, str]] = None,
                 ros_distro: str = ROS_DISTRO):
        checks.one_of("compression", compression, tuple(COMPRESSIONS))
        self.bag_dir = check_new_bag_folder(bag_dir)
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.compression = compression or "none"
        self.mcap_path = self.bag_dir / f"{file_stem or self.bag_dir.name}_0.mcap"
        self.metadata_path = self.bag_dir / "metadata.yaml"
        self._custom_data = dict(custom_data or {})
        self._ros_distro = ros_distro
        self._raw = open(self.mcap_path, "xb", buffering=0)
        self._mcap = Writer(_DirectFile(self._raw), chunk_size=int(chunk_size),
                            compression=COMPRESSIONS[compression])
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._lock = threading.Lock()
        self._closed = False
        self._schemas: Dict[str, int] = {}
        self._topics: Dict[str, TopicInfo] = {}
        self._counts: List[int] = [0]          # by channel id (ids start at 1)
        self._t_min = INFINITE_NS
        self._t_max = 0
        self._bytes = 0

    # ------------------------------------------------------------------ topics
    def add_topic(self, name: str, msg_type: str, offered_qos_profiles: Iterable[Mapping] = (),
                  definition: Optional[str] = None, encoding: Optional[str] = None,
                  type_hash: Optional[str] = None) -> int:
        """Register a topic (its schema once per type); returns the channel id for :meth:`write`.

        ``definition``/``encoding`` default to the full definition from the installed interface
        files (an empty schema if there is none); ``type_hash`` to the installed RIHS01 hash.
        """
        msg_type = definitions.normalize_type(msg_type)
        profiles = [dict(p) for p in offered_qos_profiles]
        with self._lock:
            if self._closed:
                raise RuntimeError("bag is closed")
            if name in self._topics:
                return self._topics[name].channel_id
            schema_id = self._schemas.get(msg_type)
            if schema_id is None:
                if definition is None:
                    try:
                        encoding, definition = definitions.full_definition(msg_type)
                    except (definitions.DefinitionNotFound, ValueError, RecursionError):
                        encoding, definition = "", ""
                schema_id = self._mcap.register_schema(
                    name=msg_type, encoding=encoding if encoding is not None else "ros2msg",
                    data=(definition.encode("utf-8") if isinstance(definition, str)
                          else bytes(definition)))
                self._schemas[msg_type] = schema_id
            if type_hash is None:
                type_hash = definitions.type_hash(msg_type)
            cid = self._mcap.register_channel(
                topic=name, message_encoding=SERIALIZATION_FORMAT, schema_id=schema_id,
                metadata={"offered_qos_profiles": qos_yaml(profiles), "topic_type_hash": type_hash})
            while len(self._counts) <= cid:
                self._counts.append(0)
            self._topics[name] = TopicInfo(name, msg_type, profiles, type_hash, cid)
            return cid

    @property
    def topics(self) -> Dict[str, TopicInfo]:
        """The topics registered so far, by name."""
        return dict(self._topics)

    # ------------------------------------------------------------------ messages
    def write(self, channel_id: int, log_time: int, data: bytes, publish_time: int = 0,
              sequence: int = 0) -> bool:
        """Append one serialized message (times in ns since the epoch). False once closed."""
        with self._lock:
            if self._closed:
                return False
            self._mcap.add_message(channel_id, log_time, data, publish_time or log_time,
                                   sequence & 0xFFFFFFFF)
            self._counts[channel_id] += 1
            self._bytes += len(data)
            if log_time < self._t_min:
                self._t_min = log_time
            if log_time > self._t_max:
                self._t_max = log_time
            return True

    def flush(self) -> None:
        """Finish the open chunk and hand it to the OS (no fsync): it survives a crash."""
        with self._lock:
            if not self._closed:
                self._mcap.flush()

    # ------------------------------------------------------------------ state
    @property
    def closed(self) -> bool:
        """True once :meth:`close` has finished the bag."""
        return self._closed

    @property
    def message_count(self) -> int:
        """Messages written so far, on all topics."""
        return sum(self._counts)

    @property
    def bytes_written(self) -> int:
        """Payload bytes written so far."""
        return self._bytes

    def channel_count(self, channel_id: int) -> int:
        """Messages written on one channel."""
        return self._counts[channel_id]

    def message_counts(self) -> Dict[str, int]:
        """Messages written per topic."""
        return {name: self._counts[t.channel_id] for name, t in self._topics.items()}

    def metadata(self) -> Dict:
        """The ``rosbag2_bagfile_information`` of the bag as it is now (version 9)."""
        count = self.message_count
        start = self._t_min if count else 0
        duration = max(0, self._t_max - self._t_min) if count else 0
        rel = self.mcap_path.name
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type,
                                    "serialization_format": SERIALIZATION_FORMAT,
                                    "offered_qos_profiles": [dict(p) for p in
                                                             t.offered_qos_profiles],
                                    "type_description_hash": t.type_hash},
                 "message_count": self._counts[t.channel_id]}
                for t in self._topics.values()],
            # chunk compression is inside the MCAP file: no rosbag2-level compression
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [rel],
            "files": [{"path": rel, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": dict(self._custom_data) or None,
            "ros_distro": self._ros_distro,
        }

    def close(self) -> Dict:
        """Finish the MCAP file (rosbag2 metadata record, summary, footer) and write
        ``metadata.yaml``. Idempotent; returns the bag's metadata."""
        with self._lock:
            if self._closed:
                return self.metadata()
            self._closed = True
            info = self.metadata()
            try:
                self._mcap.flush()
                self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
                    info, default_flow_style=False, sort_keys=False)})
                self._mcap.finish()
            finally:
                self._raw.close()
            write_text_atomic(self.metadata_path,
                              yaml.safe_dump({"rosbag2_bagfile_information": info},
                                             default_flow_style=False, sort_keys=False))
            return info

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
