"""Bag tools: rosbag2 bags (storage ``mcap``, metadata version 9) without rosbag2.

- :mod:`.writer`      :class:`BagWriter` — the bag folder, the MCAP file (``mcap`` library),
                      metadata.yaml; QoS profiles as rosbag2 writes them. No rclpy.
- :mod:`.definitions` full ``ros2msg`` definitions and RIHS01 hashes from the installed
                      interface files. No rclpy.
- :mod:`.recover`     :func:`recover` — a finished bag from a killed recorder's file. No rclpy.
- :mod:`.replay`      :class:`Player` (timing core, no rclpy) and :func:`replay` (the node).
- :mod:`.bench`       :func:`bench_recorder` — rate, MB/s, loss, CPU per message vs a bare
                      raw subscription.
The node shells are :mod:`biped_controller.nodes.recorder_node` and
:mod:`biped_controller.nodes.replay_node`.
"""
# (the functions ``recover`` and ``replay`` share their module's name: import them from
# ``biped_controller.bags.recover`` / ``biped_controller.bags.replay``)
__all__ = ["BagWriter", "Recovered", "qos_dict"]

_LAZY = {"BagWriter": "writer", "qos_dict": "writer", "Recovered": "recover"}


def __getattr__(name):  # lazy: ``python -m biped_controller.bags.recover`` runs cleanly
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
