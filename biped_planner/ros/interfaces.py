"""Message classes by type name, among the installed ROS interface packages only (no rclpy).

A type name comes from data (a bag's schema, a topic advertised on the graph): it is never
used to import an arbitrary module. ``pkg/msg/Type`` resolves only when the ament index of a
ROS prefix (``$AMENT_PREFIX_PATH``, then the interpreter's prefix) lists ``pkg`` as an
interface package (resource ``rosidl_interfaces``) declaring ``msg/Type``; then the generated
module ``pkg.msg`` is imported.
"""
from __future__ import annotations

import functools
import importlib
from pathlib import Path

from biped_controller.bags.definitions import prefixes, split_type

#: The ament index resource that lists a package's interfaces (``msg/Type.msg`` ...).
RESOURCE = Path("share") / "ament_index" / "resource_index" / "rosidl_interfaces"


@functools.lru_cache(maxsize=None)
def declared_interfaces(package: str) -> frozenset[str]:
    """The interfaces an installed package declares (``msg/Type`` ...); empty if it is none."""
    if not package.isidentifier():
        return frozenset()
    for prefix in prefixes():
        index = prefix / RESOURCE / package
        if index.is_file():
            names = index.read_text(encoding="utf-8").split()
            return frozenset(name.rsplit(".", 1)[0] for name in names)
    return frozenset()


def message_class(type_name: str):
    """The Python class of an installed message type (``pkg/msg/Type`` or ``pkg/Type``), or
    None if no interface package of a ROS prefix declares it."""
    try:
        package, kind, name = split_type(type_name)
    except ValueError:
        return None
    if kind != "msg" or f"msg/{name}" not in declared_interfaces(package):
        return None
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        return None
