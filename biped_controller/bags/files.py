"""Where a bag's MCAP data is: the one bag-file locator of the project (recover, check, replay,
analysis and the benchmarks all ask here). No rclpy.

A bag is a rosbag2 folder (``metadata.yaml`` + ``<name>_0.mcap`` ...) or a bare ``.mcap`` file.
Every file :func:`bag_files` returns starts with the MCAP magic: anything else (an empty file,
random bytes, an sqlite3 database named ``.mcap``) is a :class:`BagError` that says what the
file is, before anyone parses it.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import yaml


class BagError(ValueError):
    """The bag cannot be read at all (no such path, no MCAP file, not MCAP, a broken summary or
    metadata.yaml); the message is one line that says why."""


#: The first 8 bytes of every MCAP file (and its last 8).
MCAP_MAGIC = b"\x89MCAP0\r\n"
#: The first 16 bytes of an sqlite3 database (rosbag2's default storage before Iron).
SQLITE_MAGIC = b"SQLite format 3\x00"
#: What to do with a bag in sqlite3 storage.
SQLITE_HINT = ("rosbag2 sqlite3 storage is not supported; convert it with `rosbags-convert` or "
               "`ros2 bag convert`")


def mcap_problem(path) -> Optional[str]:
    """Why the file at ``path`` is not an MCAP file (its size and first bytes), or None if it
    starts with the MCAP magic. Reads at most 16 bytes."""
    path = Path(path)
    size = path.stat().st_size
    if size == 0:
        return f"{path} is empty (0 bytes), not an MCAP file"
    with open(path, "rb") as fh:
        head = fh.read(len(SQLITE_MAGIC))
    if head.startswith(SQLITE_MAGIC):
        return f"{path} is an sqlite3 database, not an MCAP file: {SQLITE_HINT}"
    if head.startswith(MCAP_MAGIC):
        return None
    if size < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
        return f"{path} ends inside the MCAP magic ({size} bytes): nothing was recorded"
    return f"{path} is not an MCAP file ({size} bytes starting with {head[:8]!r})"


def bag_files(bag) -> list[Path]:
    """The MCAP files of a bag, in order: ``bag`` itself if it is a file; in a folder, the
    files ``metadata.yaml`` lists (``relative_file_paths``) that exist, else every ``*.mcap``
    by name. Raises :class:`BagError` if there is none (naming an sqlite3 bag as such) or if
    one of them is not an MCAP file (:func:`mcap_problem`)."""
    path = Path(bag)
    if not path.exists():
        raise BagError(f"bag: no such file or folder: {path}")
    if path.is_file():
        files = [path]
    else:
        files = [path / Path(rel).name for rel in _listed_files(path / "metadata.yaml")]
        files = ([f for f in files if f.is_file()]
                 or sorted(p for p in path.glob("*.mcap") if p.is_file()))
    if not files:
        sqlite = sorted(p.name for p in path.iterdir() if p.suffix in (".db3", ".sqlite3"))
        hint = f" (found {', '.join(sqlite)}: {SQLITE_HINT})" if sqlite else ""
        raise BagError(f"bag: no .mcap file in {path}{hint}")
    for f in files:
        problem = mcap_problem(f)
        if problem is not None:
            raise BagError(f"bag: {problem}")
    return files


def bag_file(bag) -> Path:
    """The MCAP file of a one-file bag (a split bag is a :class:`BagError`: not supported)."""
    files = bag_files(bag)
    if len(files) > 1:
        raise BagError(f"bag: {bag} is split into {len(files)} files; only one-file bags are "
                       f"supported here")
    return files[0]


def bag_metadata(bag) -> Optional[dict]:
    """The ``rosbag2_bagfile_information`` of a bag folder's ``metadata.yaml``; None when
    ``bag`` is a file or the folder has no metadata.yaml. Raises :class:`BagError` when the
    file is there but is not rosbag2 metadata (not UTF-8, not YAML, not that mapping)."""
    path = Path(bag)
    metadata = path / "metadata.yaml"
    if not path.is_dir() or not metadata.exists():
        return None
    try:
        info = yaml.safe_load(metadata.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise BagError(f"bag: {metadata} is not UTF-8 text ({exc.reason} at byte "
                       f"{exc.start})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        why = getattr(exc, "problem", None) or type(exc).__name__
        raise BagError(f"bag: {metadata} is not valid YAML ({why}{where})") from None
    except OSError as exc:
        raise BagError(f"bag: {metadata} cannot be read ({exc.strerror or exc})") from None
    info = info.get("rosbag2_bagfile_information") if isinstance(info, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"bag: {metadata} is not rosbag2 metadata (no "
                       f"rosbag2_bagfile_information mapping)")
    return info


def _listed_files(metadata: Path) -> list[str]:
    """``relative_file_paths`` of a metadata.yaml ([] if absent or unreadable: the folder's
    own files are then used)."""
    try:
        info = yaml.safe_load(metadata.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return []
    info = info.get("rosbag2_bagfile_information") if isinstance(info, dict) else None
    files = info.get("relative_file_paths") if isinstance(info, dict) else None
    return [str(f) for f in files] if isinstance(files, list) else []
