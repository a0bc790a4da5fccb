"""Recover a bag whose recorder died (SIGKILL, power loss) or whose file was damaged: no
summary, no footer, a half-written last chunk, a chunk that fails its CRC, no
``metadata.yaml``. No rclpy here.

:func:`recover` first checks the bag (:func:`biped_controller.bags.check.check`, read-only):

- healthy (every chunk passes its CRC, footer and summary verified, metadata.yaml reads and
  names the file): nothing is touched ("nothing to recover");
- only metadata.yaml is missing or broken (the MCAP file is whole): a new metadata.yaml is
  written beside the untouched MCAP file (a broken one is kept as ``metadata.yaml.damaged``);
- otherwise every record that verifies is kept -- each chunk that passes its CRC, wherever it
  is; a damaged chunk is skipped, not the rest of the file (see :mod:`.check`) -- and written
  as a finished bag (summary, footer, ``metadata.yaml``; ``custom_data`` and ``ros_distro``
  carried over) with :class:`.writer.BagWriter`. What was dropped (messages, log-time range,
  byte range) is reported.

Nothing that was there is deleted or overwritten. The new files are written in a fresh folder
of our own beside the bag (``tempfile.mkdtemp``), fsynced, then renamed into place. In place,
the original keeps its bytes as ``<file>.damaged`` (and ``metadata.yaml.damaged``): if such a
name exists already, recover refuses (:class:`BagError`, exit code 2) before any work. A new
bag folder (``--out``, or ``<stem>_recovered`` for a loose file) must not exist or be empty.
Input that is not MCAP at all (an empty file, random bytes, an sqlite3 database) or holds no
readable message is refused the same way, saying what it is.
"""
from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Tuple

import yaml
from mcap.records import Channel, Message, Schema

from biped_planner import checks
from biped_planner.fileio import write_text_atomic

from .check import BagReport, Dropped, McapScan, check
from .files import BagError, bag_file
from .writer import BagWriter, check_new_bag_folder, parse_qos_yaml

DAMAGED_SUFFIX = ".damaged"


class Recovered(NamedTuple):
    """What :func:`recover` did and saved, and from what."""
    saved_messages: int          #: messages in the bag afterwards (all of them if left alone)
    bag_dir: Path                #: the (recovered) bag's folder, or the healthy bag itself
    topics: Dict[str, int]       #: messages per topic
    chunks: int                  #: chunks that read and passed their CRC
    complete: bool               #: nothing was lost (every message of the input is kept)
    error: Optional[str]         #: the first thing that was wrong (None if nothing was)
    damaged_file: Optional[Path]  #: where the input file was moved (in-place recovery)
    action: str = "rewritten"    #: "nothing" (healthy), "metadata" (only metadata.yaml), ...
    dropped: Tuple[Dropped, ...] = ()   #: what was lost
    report: Optional[BagReport] = None  #: the check of the input
    damaged_metadata: Optional[Path] = None  #: where the old metadata.yaml was moved


def scan(path) -> dict:
    """Every verified record of the MCAP file ``path`` (see :class:`.check.McapScan`).

    Keys: ``schemas`` {id: Schema}, ``channels`` {id: Channel}, ``records`` (Schema, Channel and
    Message records in file order), ``chunks`` (chunks that passed their CRC), ``complete``
    (the file is whole), ``error`` (the first problem, or None), ``dropped`` (what was lost).
    """
    s = McapScan(path)
    records = [r for r in s.records() if isinstance(r, (Schema, Channel, Message))]
    return {"schemas": dict(s.schemas), "channels": dict(s.channels), "records": records,
            "chunks": sum(1 for c in s.chunks if c.ok), "complete": not s.problems,
            "error": s.problems[0] if s.problems else None, "dropped": list(s.dropped)}


def recover(bag, out_dir=None, compression: str = "zstd") -> Recovered:
    """Make ``bag`` (a bag folder or an .mcap file) a finished bag of what is readable in it.

    ``out_dir`` None and ``bag`` a folder: in place (the input file is kept as
    ``<file>.damaged``). Otherwise a new bag folder ``out_dir`` (must not exist or be empty;
    default for a loose file: ``<stem>_recovered`` beside it) and the input is left untouched.
    A healthy bag is left alone. Raises :class:`BagError` (nothing changed) for input that is
    not a bag, holds no readable message, or when an in-place recovery would have to replace
    a ``.damaged`` file. Returns :class:`Recovered` (``saved_messages`` first).
    """
    src = bag_file(bag)                                   # BagError: not MCAP, says what it is
    bag = Path(bag)
    report = check(bag)
    if report.healthy:
        return _result(report, "nothing", bag, report.messages, report.topics)
    if report.messages == 0:
        raise BagError(f"bag: {src} holds no readable message ({report.size_bytes} bytes; "
                       f"{(report.problems or [report.metadata_problem])[0]}): nothing to "
                       f"recover, nothing changed")
    if out_dir is None and bag.is_file():
        out_dir = src.with_name(src.stem + "_recovered")   # a loose file: a new bag beside it
    meta = _carried_metadata(report)
    if out_dir is not None:
        return _recover_into(src, Path(out_dir), report, meta, compression)
    if report.mcap_healthy:
        return _write_metadata_only(src, bag, report, meta)
    return _recover_in_place(src, bag, report, meta, compression)


# ----------------------------------------------------------------------------- the ways
def _recover_into(src: Path, out: Path, report: BagReport, meta: dict,
                  compression: str) -> Recovered:
    """A new bag folder ``out`` (absent or empty) from what reads in ``src``."""
    check_new_bag_folder(out)                             # refused before any work
    out.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.recovering-", dir=out.parent))
    created: List[Path] = []
    try:
        writer, counts, chunks, scan_ = _rewrite(src, work, out.name, meta, compression, created)
        os.rename(work, out)                              # absent or empty: never replaces data
    except BaseException:
        _remove(work, created)
        raise
    _fsync_dir(out.parent)
    return _result(report, "rewritten", out, sum(counts.values()), counts, chunks, scan_)


def _recover_in_place(src: Path, bag_dir: Path, report: BagReport, meta: dict,
                      compression: str) -> Recovered:
    """Rewrite the bag folder's MCAP file and metadata.yaml; the originals become
    ``*.damaged``."""
    damaged = src.with_name(src.name + DAMAGED_SUFFIX)
    metadata = bag_dir / "metadata.yaml"
    stem = src.name[:-len("_0.mcap")] if src.name.endswith("_0.mcap") else src.stem
    target = bag_dir / f"{stem}_0.mcap"
    _refuse_existing(damaged, metadata if metadata.exists() else None, target, src)
    work = Path(tempfile.mkdtemp(prefix=f".{bag_dir.name}.recovering-", dir=bag_dir.parent))
    created: List[Path] = []
    swapped = False
    try:
        writer, counts, chunks, scan_ = _rewrite(src, work, stem, meta, compression, created)
        # the original keeps its bytes under the .damaged name (a link: refuses to replace),
        # then the new file takes the bag's name in one rename
        _link(src, damaged)
        created.append(damaged)                   # ours until the original's name is given up
        if target == src:
            os.replace(writer.mcap_path, target)
        else:
            _link(writer.mcap_path, target)
            os.unlink(src)                                # its bytes stay at .damaged
        swapped = True
        created.remove(damaged)
        moved_meta = _install_metadata(work / "metadata.yaml", metadata)
        _fsync_dir(bag_dir)
    except BaseException:
        if not swapped and damaged in created:            # the original still has its name
            with contextlib.suppress(FileNotFoundError):
                damaged.unlink()
        _remove(work, created)
        raise
    _remove(work, created)
    return _result(report, "rewritten", bag_dir, sum(counts.values()), counts, chunks, scan_,
                   damaged=damaged, damaged_metadata=moved_meta)


def _write_metadata_only(src: Path, bag_dir: Path, report: BagReport,
                         meta: dict) -> Recovered:
    """The MCAP file is whole: give it a metadata.yaml, leaving the file itself untouched --
    the rosbag2 metadata record the file carries when it agrees with the file's messages,
    else what BagWriter writes for the file's records (a throwaway copy in our work folder)."""
    metadata = bag_dir / "metadata.yaml"
    _refuse_existing(None, metadata if metadata.exists() else None, None, src)
    work = Path(tempfile.mkdtemp(prefix=f".{bag_dir.name}.recovering-", dir=bag_dir.parent))
    created: List[Path] = []
    try:
        embedded = report.rosbag2_metadata
        if isinstance(embedded, dict) and embedded.get("message_count") == report.messages \
                and isinstance(embedded.get("topics_with_message_count"), list):
            info, counts, chunks, scan_ = dict(embedded), report.topics, None, None
            if "custom_data" in meta:
                info["custom_data"] = meta["custom_data"]
        else:
            stem = src.name[:-len("_0.mcap")] if src.name.endswith("_0.mcap") else src.stem
            writer, counts, chunks, scan_ = _rewrite(src, work, stem, meta, "none", created)
            info = writer.metadata()
        created.append(work / "metadata.yaml")
        info["relative_file_paths"] = [src.name]          # the untouched file's own name
        for entry in info.get("files") or []:
            entry["path"] = src.name
        write_text_atomic(work / "metadata.yaml",
                          yaml.safe_dump({"rosbag2_bagfile_information": info},
                                         default_flow_style=False, sort_keys=False))
        moved_meta = _install_metadata(work / "metadata.yaml", metadata)
        _fsync_dir(bag_dir)
    except BaseException:
        _remove(work, created)
        raise
    _remove(work, created)
    return _result(report, "metadata", bag_dir, sum(counts.values()), counts, chunks, scan_,
                   damaged_metadata=moved_meta)


# ----------------------------------------------------------------------------- pieces
def _rewrite(src: Path, work: Path, stem: str, meta: dict, compression: str,
             created: List[Path]):
    """Write every verified record of ``src`` into a new bag in the (empty, ours) folder
    ``work``; fsync it. Returns (writer, counts per topic, chunks read, the scan)."""
    writer = BagWriter(work, compression=compression, file_stem=stem,
                       custom_data=meta.get("custom_data"),
                       **({"ros_distro": meta["ros_distro"]} if meta.get("ros_distro") else {}))
    created += [writer.mcap_path, writer.metadata_path]
    found = McapScan(src)
    ids: Dict[int, int] = {}
    try:
        for rec in found.records():
            if isinstance(rec, Channel):
                if rec.id in ids:
                    continue
                schema = found.schemas.get(rec.schema_id)
                chan_meta = rec.metadata or {}
                ids[rec.id] = writer.add_topic(
                    rec.topic, schema.name if schema else "unknown/msg/Unknown",
                    parse_qos_yaml(chan_meta.get("offered_qos_profiles", "")),
                    definition=schema.data if schema else b"",
                    encoding=schema.encoding if schema else "",
                    type_hash=chan_meta.get("topic_type_hash", ""))
            elif isinstance(rec, Message):
                cid = ids.get(rec.channel_id)
                if cid is not None:
                    writer.write(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
    finally:
        writer.close()
    _fsync_file(writer.mcap_path)                         # metadata.yaml: write_text_atomic
    return writer, writer.message_counts(), sum(1 for c in found.chunks if c.ok), found


def _carried_metadata(report: BagReport) -> dict:
    """custom_data and ros_distro of the original: its metadata.yaml's if it reads, else the
    rosbag2 metadata record inside the MCAP file."""
    out = {}
    for source in (report.bag_metadata, report.rosbag2_metadata):
        if not isinstance(source, dict):
            continue
        custom = source.get("custom_data")
        if "custom_data" not in out and isinstance(custom, dict):
            out["custom_data"] = {str(k): str(v) for k, v in custom.items()}
        distro = source.get("ros_distro")
        if "ros_distro" not in out and isinstance(distro, str) and distro:
            out["ros_distro"] = distro
    return out


def _refuse_existing(damaged: Optional[Path], metadata: Optional[Path],
                     target: Optional[Path], src: Path) -> None:
    """Refuse (BagError, nothing changed yet) when a name we would move an original to, or
    write a new file at, is taken."""
    taken = []
    if damaged is not None and (damaged.exists() or damaged.is_symlink()):
        taken.append(damaged)
    if metadata is not None:
        old = metadata.with_name(metadata.name + DAMAGED_SUFFIX)
        if old.exists() or old.is_symlink():
            taken.append(old)
    if target is not None and target != src and (target.exists() or target.is_symlink()):
        taken.append(target)
    if taken:
        raise BagError(f"bag: {taken[0]} exists (an earlier recovery's original?): recover "
                       f"never replaces it; move it away first (nothing changed)")


def _install_metadata(new: Path, metadata: Path) -> Optional[Path]:
    """Put the new metadata.yaml in place; an old one keeps its bytes as
    ``metadata.yaml.damaged``. Returns where the old one went (None: there was none)."""
    if metadata.exists():
        old = metadata.with_name(metadata.name + DAMAGED_SUFFIX)
        _link(metadata, old)
        os.replace(new, metadata)
        return old
    _link(new, metadata)
    os.unlink(new)
    return None


def _link(src: Path, dst: Path) -> None:
    """Give ``src`` the second name ``dst``, refusing (FileExistsError) if ``dst`` exists:
    the no-replace half of a move. Where hard links are not supported: a rename after a
    check."""
    try:
        os.link(src, dst)
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
            raise
        if dst.exists() or dst.is_symlink():
            raise FileExistsError(errno.EEXIST, "exists", str(dst)) from None
        os.rename(src, dst)


def _remove(work: Path, created: List[Path]) -> None:
    """Remove what we created in our own work folder, then the folder if it is empty (it is
    ours: mkdtemp); nothing else."""
    for path in created:
        with contextlib.suppress(FileNotFoundError):
            if path.parent == work:
                path.unlink()
    for leftover in work.glob(".metadata.yaml.*.tmp"):   # write_text_atomic's, if interrupted
        with contextlib.suppress(FileNotFoundError):
            leftover.unlink()
    with contextlib.suppress(FileNotFoundError, OSError):
        work.rmdir()


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    """Make the renames in ``path`` durable (where directories can be fsynced)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _result(report: BagReport, action: str, bag_dir: Path, saved: int, topics: Dict[str, int],
            chunks: Optional[int] = None, scan_: Optional[McapScan] = None,
            damaged: Optional[Path] = None, damaged_metadata: Optional[Path] = None) -> Recovered:
    problems = report.problems + ([report.metadata_problem] if report.metadata_problem else [])
    return Recovered(
        saved_messages=saved, bag_dir=bag_dir, topics=dict(topics),
        chunks=sum(1 for c in report.chunks if c.ok) if chunks is None else chunks,
        complete=not report.dropped, error=problems[0] if problems else None,
        damaged_file=damaged, action=action, dropped=tuple(report.dropped), report=report,
        damaged_metadata=damaged_metadata)


def main(argv=None) -> int:
    """``biped bag recover BAG [--out DIR] [--compression zstd|lz4|none]``."""
    import sys

    ap = checks.OneLineParser(prog="biped bag recover", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", help="bag folder or .mcap file")
    ap.add_argument("--out", default=None, help="write the recovered bag here (default: in place)")
    ap.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    args = ap.parse_args(argv)
    try:
        r = recover(args.bag, args.out, args.compression)
    except (OSError, ValueError) as exc:
        sys.stderr.write(f"biped bag recover: error: {exc}\n")
        return 2
    say = sys.stdout.write
    if r.action == "nothing":
        say(f"nothing to recover: {args.bag} is healthy ({r.saved_messages} messages in "
            f"{r.chunks} chunks, every CRC passes, footer and summary verified"
            f"{', metadata.yaml reads' if Path(args.bag).is_dir() else ''})\n")
        return 0
    if r.action == "metadata":
        say(f"wrote {r.bag_dir / 'metadata.yaml'} for the untouched, healthy "
            f"{r.report.file.name} ({r.saved_messages} messages; was: {r.error})\n")
        if r.damaged_metadata:
            say(f"the old metadata.yaml is kept as {r.damaged_metadata}\n")
        return 0
    state = ("complete (nothing lost)" if r.complete
             else "truncated" if r.report.truncated else "damaged")
    say(f"recovered {r.saved_messages} messages in {r.chunks} chunks from a {state} file "
        f"into {r.bag_dir}\n")
    for topic, n in sorted(r.topics.items()):
        say(f"  {topic}: {n}\n")
    if r.dropped:
        lost = r.report.lost_messages
        say(f"dropped {'an unknown number of' if lost is None else lost} messages "
            f"in {len(r.dropped)} part(s):\n")
        for d in r.dropped:
            say(f"  {d.line(r.report.start_ns)}\n")
    elif r.error:
        say(f"nothing was lost; what was wrong: {r.error}\n")
    if r.damaged_file:
        say(f"the original file is kept as {r.damaged_file}\n")
    if r.damaged_metadata:
        say(f"the old metadata.yaml is kept as {r.damaged_metadata}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
