"""Where a bag's MCAP data is: the one bag-file locator of the project (recover, replay,
analysis and the benchmarks all ask here). No rclpy.

A bag is a rosbag2 folder (``metadata.yaml`` + ``<name>_0.mcap`` ...) or a bare ``.mcap`` file.
"""
from __future__ import annotations

from pathlib import Path

import yaml


class BagError(ValueError):
    """The bag cannot be read at all (no such path, no MCAP file); the message says why."""


def bag_files(bag) -> list[Path]:
    """The MCAP files of a bag, in order: ``bag`` itself if it is a file; in a folder, the
    files ``metadata.yaml`` lists (``relative_file_paths``) that exist, else every ``*.mcap``
    by name. Raises :class:`BagError` if there is none (naming an sqlite3 bag as such)."""
    path = Path(bag)
    if not path.exists():
        raise BagError(f"bag: no such file or folder: {path}")
    if path.is_file():
        return [path]
    files = [path / Path(rel).name for rel in _listed_files(path / "metadata.yaml")]
    files = ([f for f in files if f.is_file()]
             or sorted(p for p in path.glob("*.mcap") if p.is_file()))
    if not files:
        sqlite = sorted(p.name for p in path.iterdir() if p.suffix in (".db3", ".sqlite3"))
        hint = (f" (found {', '.join(sqlite)}: sqlite3 storage is not supported, record with "
                f"-s mcap)") if sqlite else ""
        raise BagError(f"bag: no .mcap file in {path}{hint}")
    return files


def bag_file(bag) -> Path:
    """The MCAP file of a one-file bag (a split bag is a :class:`BagError`: not supported)."""
    files = bag_files(bag)
    if len(files) > 1:
        raise BagError(f"bag: {bag} is split into {len(files)} files; only one-file bags are "
                       f"supported here")
    return files[0]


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
