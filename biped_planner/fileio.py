"""Writing a file that someone may be reading: atomically (the one implementation the project
uses for every summary, report, plan and metadata file it writes); and checking, before the
work that fills an output file, that it can be written."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from .checks import FieldError


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` so that a reader sees the old file or the whole new
    one, never a part: a temporary file of our own beside it, fsync, then a rename over
    ``path``. The folder is created if needed. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)                           # ours: the temporary file only
        raise
    return path


def check_output_file(field_name: str, path) -> Path:
    """Check that ``path`` can be written later (before the work that fills it is done): not a
    folder, and its folder (or the first existing one above it) takes a new file (a probe file
    of ours is created there and removed). FieldError naming ``field_name`` if not."""
    path = Path(path)
    if path.is_dir():
        raise FieldError(f"{field_name}: {path} is a folder, not a file")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise FieldError(f"{field_name}: cannot create {path}: {parent} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise FieldError(f"{field_name}: cannot write {path}: {exc.strerror or exc}") \
            from None
    return path
