"""Recover a bag whose recorder died (SIGKILL, power loss): no summary, no footer, maybe a
half-written last chunk and no ``metadata.yaml``. No rclpy here.

:func:`recover` reads the MCAP file record by record with the ``mcap`` library's stream reader
(CRC validation on), keeps every chunk that decodes completely (and its schemas, channels and
messages; loose records outside chunks too), stops at the first record that does not read, and
writes a finished bag (summary, footer, ``metadata.yaml``) with :class:`.writer.BagWriter`.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional

from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from .files import bag_file
from .writer import BagWriter, parse_qos_yaml

DAMAGED_SUFFIX = ".damaged"


class Recovered(NamedTuple):
    """What :func:`recover` saved, and from what."""
    saved_messages: int          #: messages written to the recovered bag
    bag_dir: Path                #: the recovered bag's folder
    topics: Dict[str, int]       #: messages per topic
    chunks: int                  #: complete chunks read
    complete: bool               #: the input had its footer (nothing was lost)
    error: Optional[str]         #: why reading stopped early (None if complete)
    damaged_file: Optional[Path]  #: where the input file was moved (in-place recovery)


def scan(path) -> dict:
    """Read ``path`` record by record; return what decodes completely.

    Keys: ``schemas`` {id: Schema}, ``channels`` {id: Channel}, ``records`` (Schema, Channel and
    Message records in file order), ``chunks`` (complete chunks), ``complete`` (footer reached),
    ``error`` (str or None).
    """
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    records: List = []
    chunks = 0
    complete = False
    error = None
    in_data = True

    def take(rec) -> None:
        if isinstance(rec, Schema):
            schemas.setdefault(rec.id, rec)
            records.append(rec)
        elif isinstance(rec, Channel):
            channels.setdefault(rec.id, rec)
            records.append(rec)
        elif isinstance(rec, Message):
            records.append(rec)

    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, validate_crcs=True)
        it = reader.records
        while True:
            try:
                rec = next(it)
            except StopIteration:
                break
            except Exception as exc:  # truncated or corrupt record: stop here
                error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
                break
            if isinstance(rec, Footer):
                complete = True
                continue
            if isinstance(rec, DataEnd):
                in_data = False           # the summary repeats schemas/channels: not needed
                continue
            if not in_data:
                continue
            if isinstance(rec, Chunk):
                try:
                    inner = breakup_chunk(rec, validate_crc=True)
                except Exception as exc:
                    error = f"chunk {chunks + 1}: {type(exc).__name__}: {exc}"
                    break
                chunks += 1
                for r in inner:
                    take(r)
            else:
                take(rec)
    if complete:
        error = None
    return {"schemas": schemas, "channels": channels, "records": records, "chunks": chunks,
            "complete": complete, "error": error}


def recover(bag, out_dir=None, compression: str = "zstd") -> Recovered:
    """Rebuild a finished bag from what is readable in ``bag`` (a bag folder or an .mcap file).

    ``out_dir`` None and ``bag`` a folder: in place — the input file is kept as
    ``<file>.damaged`` and the bag folder gets a finished ``<name>_0.mcap`` and
    ``metadata.yaml``. Otherwise a new bag folder
    ``out_dir`` (must not exist or be empty; default for a loose file: ``<stem>_recovered``
    beside it) is written and the input is left untouched.
    Returns :class:`Recovered` (``saved_messages`` first).
    """
    src = bag_file(bag)
    if out_dir is None and Path(bag).is_file():
        out_dir = src.with_name(src.stem + "_recovered")   # a loose file: a new bag beside it
    in_place = out_dir is None
    if in_place:
        bag_dir = Path(bag)
        stem = src.name[:-len("_0.mcap")] if src.name.endswith("_0.mcap") else src.stem
        work = bag_dir.parent / f".{bag_dir.name}.recovering"
        if work.exists():
            shutil.rmtree(work)
        target = work
    else:
        bag_dir = Path(out_dir)
        stem = None
        target = bag_dir

    found = scan(src)
    writer = BagWriter(target, compression=compression, file_stem=stem)
    ids: Dict[int, int] = {}
    try:
        for rec in found["records"]:
            if isinstance(rec, Channel):
                if rec.id in ids:
                    continue
                schema = found["schemas"].get(rec.schema_id)
                meta = rec.metadata or {}
                ids[rec.id] = writer.add_topic(
                    rec.topic, schema.name if schema else "unknown/msg/Unknown",
                    parse_qos_yaml(meta.get("offered_qos_profiles", "")),
                    definition=schema.data if schema else b"",
                    encoding=schema.encoding if schema else "",
                    type_hash=meta.get("topic_type_hash", ""))
            elif isinstance(rec, Message):
                cid = ids.get(rec.channel_id)
                if cid is not None:
                    writer.write(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
    finally:
        writer.close()
    counts = writer.message_counts()

    damaged = None
    if in_place:
        damaged = src.with_name(src.name + DAMAGED_SUFFIX)
        if damaged.exists():
            damaged.unlink()
        os.replace(src, damaged)
        for name in (writer.mcap_path.name, "metadata.yaml"):
            os.replace(work / name, bag_dir / name)
        shutil.rmtree(work, ignore_errors=True)

    return Recovered(saved_messages=sum(counts.values()), bag_dir=bag_dir, topics=counts,
                     chunks=found["chunks"], complete=found["complete"], error=found["error"],
                     damaged_file=damaged)


def main(argv=None) -> int:
    """``biped bag recover BAG [--out DIR] [--compression zstd|lz4|none]``."""
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="biped bag recover", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", help="bag folder or .mcap file")
    ap.add_argument("--out", default=None, help="write the recovered bag here (default: in place)")
    ap.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    args = ap.parse_args(argv)
    try:
        r = recover(args.bag, args.out, args.compression)
    except (OSError, ValueError) as exc:
        sys.stderr.write(f"biped bag recover: error: {exc}\n")
        return 2
    state = "complete (nothing lost)" if r.complete else f"truncated ({r.error})"
    sys.stdout.write(f"recovered {r.saved_messages} messages in {r.chunks} chunks from a {state} "
                     f"file into {r.bag_dir}\n")
    for topic, n in sorted(r.topics.items()):
        sys.stdout.write(f"  {topic}: {n}\n")
    if r.damaged_file:
        sys.stdout.write(f"the original file is kept as {r.damaged_file}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
