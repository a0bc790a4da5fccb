"""Reading a recorded run: the decoded messages of a rosbag2 (MCAP) bag, no ROS installation.

A bag is a rosbag2 folder or one ``.mcap`` file (located by
:func:`biped_controller.bags.files.bag_files`). Its messages are CDR under ``ros2msg`` schemas
and are decoded by ``mcap_ros2`` into plain namespaces with the fields of the ``.msg`` files
(no generated message classes, no rclpy).

Conventions: the log time kept with each message is the recorder's receive time (ns); the
analysis itself works with header stamps (sim time), which :mod:`.run` takes from the
messages. Nothing here interprets a message: what cannot be read (a topic whose schema cannot
be decoded, one message that fails to decode, a truncated file) becomes a line of
:attr:`BagData.problems`, and what could be read is kept.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from biped_controller.bags.files import BagError, bag_files

#: The topics the analysis reads.
T_JOINTS = "/joint_states"               # sensor_msgs/JointState: the six physical joints
T_CONTACT = "/biped/contact"             # biped_msgs/ContactState: stance leg, steps, falls
T_COMMAND = "/biped/command"             # biped_msgs/JointCommand: efforts and switch impulses
T_WALKER = "/biped/walker_state"         # biped_msgs/WalkerState: the controller's view
T_PLAN = "/biped/gait_plan"              # biped_msgs/GaitPlan: the plans in force
TOPICS = (T_JOINTS, T_CONTACT, T_COMMAND, T_WALKER, T_PLAN)

#: What decoding the bytes of one message with a valid decoder raises (mcap_ros2's CdrReader:
#: struct.error past the end of the data, ValueError for a bad header or string
#: (UnicodeDecodeError), RuntimeError for a seek outside the data, NotImplementedError (a
#: RuntimeError) for wstring fields). Checked by feeding mutated and truncated messages of
#: every topic of a demo bag to their decoders.
_MESSAGE_DECODE_ERRORS = (ValueError, RuntimeError, struct.error)


@dataclass
class BagData:
    """The decoded messages of a bag (what :func:`read_bag` returns)."""

    #: The MCAP files read, in order (paths as strings).
    files: list[str]
    #: topic -> [(log_time_ns, decoded message)], in file order (not sorted), for the topics
    #: asked for; a topic without a decodable message is absent.
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)
    #: topic -> schema name (``pkg/msg/Type``), for every topic of the bag.
    types: dict[str, str] = field(default_factory=dict)
    #: topic -> number of messages in the bag (decoded or not), for every topic of the bag.
    counts: dict[str, int] = field(default_factory=dict)
    #: What could not be read, one line each.
    problems: list[str] = field(default_factory=list)


def read_bag(bag_path, topics=TOPICS) -> BagData:
    """Decode the messages of ``topics`` (None: all) of the bag at ``bag_path``.

    A topic whose schema cannot be decoded, one message that fails to decode, or a truncated
    file (a recorder killed mid-run: read up to the first incomplete record) is noted in
    ``problems``; what could be read is kept. Raises :class:`BagError` when there is no MCAP
    file or a file is not readable at all.
    """
    from mcap.reader import NonSeekingReader, SeekingReader
    from mcap_ros2.decoder import DecoderFactory

    data = BagData(files=[str(f) for f in bag_files(bag_path)])
    factory = DecoderFactory()
    decoders: dict = {}                  # (file, channel id) -> decoder, None: not decodable

    def decoder_for(topic, schema, channel):
        try:
            dec = factory.decoder_for(channel.message_encoding, schema)
        except Exception as exc:         # noqa: BLE001 - see below
            # A foreign or damaged schema text: mcap_ros2's vendored rosidl parser raises
            # what it happens to hit (its InvalidSpecification / InvalidValue, and IndexError,
            # TypeError, NameError, NotImplementedError, ValueError; McapError), so any
            # exception of this one library call means "this topic cannot be decoded".
            data.problems.append(f"{topic}: cannot decode ({exc})")
            return None
        if dec is None:
            data.problems.append(f"{topic}: cannot decode (encoding {channel.message_encoding!r}, "
                                 f"schema encoding {getattr(schema, 'encoding', None)!r})")
        return dec

    def take(path, schema, channel, message):
        topic = channel.topic
        data.counts[topic] = data.counts.get(topic, 0) + 1
        if schema is not None:
            data.types.setdefault(topic, schema.name)
        if topics is not None and topic not in topics:
            return
        key = (path, channel.id)
        if key not in decoders:
            decoders[key] = decoder_for(topic, schema, channel)
        dec = decoders[key]
        if dec is None:
            return
        try:
            msg = dec(message.data)
        except _MESSAGE_DECODE_ERRORS as exc:
            data.problems.append(f"{topic}: a message failed to decode ({exc})")
            return
        data.messages.setdefault(topic, []).append((message.log_time, msg))

    for path in data.files:
        with open(path, "rb") as fh:
            # the summary-based reader first; a file without a valid footer (a recorder killed
            # mid-run) is then read as a stream, up to the first incomplete record
            read, error = _read_messages(SeekingReader, fh, path, take)
            if error is not None and read == 0:
                fh.seek(0)
                read, error = _read_messages(NonSeekingReader, fh, path, take)
        if error is None:
            continue
        if read == 0 and not data.counts:
            raise BagError(f"bag: {path} is not a readable MCAP file ({error})") from None
        data.problems.append(f"{Path(path).name}: read stopped after {read} messages "
                             f"({type(error).__name__}: {error}); the rest of the file is lost")
    return data


def _read_messages(kind, fh, path, take) -> tuple[int, Exception | None]:
    """Pass each message of the open MCAP file ``fh`` (read with the mcap reader class
    ``kind``) to ``take(path, schema, channel, message)``; return (messages read, the error
    that stopped the reading or None).

    Only the mcap reader runs inside the ``try``: a truncated or corrupt MCAP makes the reader
    and its decompressors raise many types (mcap's McapError / EndOfFile /
    RecordLengthLimitExceeded / InvalidMagic, struct.error, KeyError, OverflowError,
    UnicodeDecodeError, zstandard.ZstdError: found by reading truncated and corrupted demo
    bags, which have zstd chunks; lz4 chunks add lz4's own errors), all meaning "the file
    ends here". ``take`` (the analysis' own code) runs outside it, so its errors propagate.
    """
    def records():
        yield from kind(fh).iter_messages(log_time_order=False)   # the constructor reads too

    read = 0
    messages = records()
    while True:
        try:
            schema, channel, message = next(messages)
        except StopIteration:
            return read, None
        except Exception as exc:          # noqa: BLE001 - a damaged file, see above
            return read, exc
        take(path, schema, channel, message)
        read += 1
