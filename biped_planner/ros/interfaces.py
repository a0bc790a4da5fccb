"""Message classes by type name (no rclpy: the generated message packages only)."""
from __future__ import annotations

import importlib


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` or ``pkg/Type`` (None if it does not import)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        return None
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        return None
