"""Message definitions for bag schemas, from the interface files of the ROS prefix (no rclpy).

A ``ros2msg`` schema, as rosbag2's MCAP storage writes it, is the type's own ``.msg`` text
followed by every type it depends on (recursively, each once), each preceded by a line of 80
``=`` and ``MSG: pkg/msg/Type``. The files come from ``<prefix>/share/<pkg>/msg/<Type>.msg`` for
each prefix of ``$AMENT_PREFIX_PATH`` (then the running interpreter's prefix, which is the ROS
prefix of a venv of ROS wheels). A type with no ``.msg`` falls back to its ``.idl`` files
(``ros2idl``, ``IDL: pkg/msg/Type`` delimiters), as rosbag2 does.

The RIHS01 type hash is read from the ``.json`` type description installed next to the
``.msg`` (Jazzy installs ``share/<pkg>/msg/<Type>.json`` with ``type_hashes``); "" if absent.
"""
from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path
from typing import List, Optional, Tuple

SEPARATOR = "=" * 80

#: Field types that are not messages (rosidl primitives).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$")
_IDL_INCLUDE_RE = re.compile(r'^\s*#include\s+["<]([A-Za-z0-9_/]+)\.idl[">]', re.MULTILINE)


class DefinitionNotFound(LookupError):
    """No interface file for a type in any prefix."""


def normalize_type(type_name: str, package_context: str = "") -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` (or ``Type`` in ``package_context``) -> ``pkg/msg/Type``."""
    if "/" not in type_name:
        if type_name == "Header":
            return "std_msgs/msg/Header"
        if not package_context:
            raise ValueError(f"type {type_name!r} has no package")
        return f"{package_context}/msg/{type_name}"
    m = _TYPE_RE.match(type_name)
    if not m:
        raise ValueError(f"type name not understood: {type_name!r}")
    pkg, ns, name = m.groups()
    return f"{pkg}/{ns or 'msg'}/{name}"


def split_type(type_name: str) -> Tuple[str, str, str]:
    """``pkg/msg/Type`` -> (pkg, 'msg', Type)."""
    pkg, ns, name = normalize_type(type_name).split("/")
    return pkg, ns, name


def prefixes() -> List[Path]:
    """The ROS prefixes searched: ``$AMENT_PREFIX_PATH`` in order, then ``sys.prefix``."""
    out: List[Path] = []
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p and Path(p) not in out:
            out.append(Path(p))
    if Path(sys.prefix) not in out:
        out.append(Path(sys.prefix))
    return out


def interface_file(type_name: str, ext: str) -> Optional[Path]:
    """The installed ``<Type>.<ext>`` of a type (first prefix that has it), or None."""
    pkg, ns, name = split_type(type_name)
    for prefix in prefixes():
        path = prefix / "share" / pkg / ns / f"{name}.{ext}"
        if path.is_file():
            return path
    return None


def msg_dependencies(text: str, package_context: str) -> List[str]:
    """Message types used by the fields of a ``.msg`` text, in order of first use (normalized)."""
    deps: List[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        base = field_type.split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVE_TYPES:
            continue
        dep = normalize_type(base, package_context)
        if dep not in deps:
            deps.append(dep)
    return deps


def idl_dependencies(text: str) -> List[str]:
    """Types an ``.idl`` text includes, in order of first include (normalized)."""
    deps: List[str] = []
    for inc in _IDL_INCLUDE_RE.findall(text):
        try:
            dep = normalize_type(inc)
        except ValueError:
            continue
        if dep not in deps:
            deps.append(dep)
    return deps


@functools.lru_cache(maxsize=None)
def _read(type_name: str, ext: str) -> str:
    path = interface_file(type_name, ext)
    if path is None:
        raise DefinitionNotFound(f"no {ext} file for {type_name} under "
                                 f"{[str(p) for p in prefixes()]}")
    return path.read_text(encoding="utf-8")


def _full_text(root: str, ext: str) -> str:
    tag = "MSG" if ext == "msg" else "IDL"
    seen = {root}

    def recurse(type_name: str, depth: int) -> str:
        if depth > 50:
            raise RecursionError(f"definition of {root} nests too deep")
        text = _read(type_name, ext)
        pkg = split_type(type_name)[0]
        deps = msg_dependencies(text, pkg) if ext == "msg" else idl_dependencies(text)
        out = text
        for dep in deps:
            if dep in seen:
                continue
            seen.add(dep)
            out += f"\n{SEPARATOR}\n{tag}: {dep}\n" + recurse(dep, depth + 1)
        return out

    body = recurse(root, 0)
    return body if ext == "msg" else f"{SEPARATOR}\nIDL: {root}\n{body}"


@functools.lru_cache(maxsize=None)
def full_definition(type_name: str) -> Tuple[str, str]:
    """(schema encoding, full text) of a message type: ``ros2msg`` or, failing that, ``ros2idl``.

    Raises :class:`DefinitionNotFound` if neither the ``.msg`` nor the ``.idl`` tree is installed.
    """
    root = normalize_type(type_name)
    try:
        return "ros2msg", _full_text(root, "msg")
    except DefinitionNotFound:
        pass
    return "ros2idl", _full_text(root, "idl")


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of a type from its installed ``.json`` type description, or ""."""
    root = normalize_type(type_name)
    path = interface_file(root, "json")
    if path is None:
        return ""
    try:
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError):
        return ""
    for entry in hashes:
        if entry.get("type_name") == root:
            return str(entry.get("hash_string", ""))
    return ""
