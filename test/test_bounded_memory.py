"""Bounded memory for the walk (issue 13 item 4): nothing the demo's nodes hold grows per
control tick.

The demo walks 2 and then 4 steps; every container reachable from the nodes' attributes (lists,
tuples, deques, dicts, sets, numpy arrays; a few levels deep, rclpy's own objects not entered)
is measured after each walk. A container may grow per step (the plant's events and footholds,
one or two entries a step), never per tick: 2 more steps are ~2000 more ticks at 1 kHz.
"""
from __future__ import annotations

import collections

import numpy as np
import pytest

from biped_controller.app.demo import DemoConfig, run_demo

#: How deep attributes are followed from a node (node.a.b.c: depth 3).
DEPTH = 4
#: Items of one container followed into (the first ones: enough for nested structures).
ITEMS_FOLLOWED = 8
#: Growth a container may have per extra step (entries or array elements). What grows per step
#: today: the plant node's events, footholds, step times and saturated substeps, the controller
#: node's peak demands and saturated periods (1 each a step here; events 2 with a push).
PER_STEP_ALLOWANCE = 4
_SIZED = (list, tuple, collections.deque, dict, set, frozenset)


def container_sizes(roots: dict, depth: int = DEPTH) -> dict:
    """{path: size} of every container reachable from ``roots`` ({name: object}): its length
    (numpy arrays: element count). Attributes are followed into objects of the project (and
    of the message packages) and into containers; rclpy's objects (publishers, timers,
    clocks, the context) are measured if they are containers, not entered."""
    sizes, seen = {}, set()

    def visit(obj, path, level):
        if id(obj) in seen or level > depth:
            return
        seen.add(id(obj))
        if isinstance(obj, np.ndarray):
            sizes[path] = obj.size
            return
        if isinstance(obj, (str, bytes, bytearray, int, float, bool, type(None))):
            return
        if isinstance(obj, _SIZED):
            sizes[path] = len(obj)
            items = obj.items() if isinstance(obj, dict) else enumerate(obj)
            for i, (key, value) in enumerate(items):
                if i >= ITEMS_FOLLOWED:
                    break
                visit(value, f"{path}[{key!r}]", level + 1)
            return
        module = type(obj).__module__ or ""
        if level > 0 and not module.startswith(("biped_", "sensor_msgs", "std_msgs",
                                                 "rosgraph_msgs", "tf2_msgs", "geometry_msgs",
                                                 "builtin_interfaces")):
            return                  # rclpy, casadi, numpy scalars, ...: not entered
        fields = dict(vars(obj)) if hasattr(obj, "__dict__") else {}
        for slot in getattr(type(obj), "__slots__", ()):
            if hasattr(obj, slot):
                fields[slot] = getattr(obj, slot)
        for name, value in fields.items():
            visit(value, f"{path}.{name}", level + 1)

    for name, obj in roots.items():
        visit(obj, name, 0)
    return sizes


def _walk_and_measure(monkeypatch, domain, steps: int) -> tuple[dict, dict]:
    """Run the demo ``steps`` steps; (container sizes of its nodes, the summary)."""
    import biped_controller.nodes.controller_node as controller_node
    import biped_controller.nodes.plant_node as plant_node
    import biped_planner.nodes.planner_node as planner_node
    import biped_planner.nodes.state_publisher_node as state_publisher_node

    made = {}
    for module, name, key in ((controller_node, "ControllerNode", "controller"),
                              (plant_node, "PlantNode", "plant"),
                              (planner_node, "PlannerNode", "planner"),
                              (state_publisher_node, "StatePublisherNode", "state_publisher")):
        cls = getattr(module, name)

        def init(self, *args, _cls=cls, _key=key, **kwargs):
            _cls.__init__(self, *args, **kwargs)
            made[_key] = self
        monkeypatch.setattr(module, name, type(name, (cls,), {"__init__": init}))
    r = run_demo(DemoConfig(steps=steps, eigenvalue=False, bag_dir=None, domain_id=domain,
                            probe_s=0), progress=lambda line: None)
    assert r["steps_walked"] == steps and not r["fell"], r["fall_reason"]
    assert set(made) == {"controller", "plant", "planner", "state_publisher"}, made
    return container_sizes(made), r


def test_container_sizes_finds_nested_containers():
    """The measure itself: lists, arrays and dicts under attributes, a few levels down."""
    class Inner:
        def __init__(self):
            self.values = [1, 2, 3]
            self.array = np.zeros((2, 5))

    class Outer:
        pass
    Outer.__module__ = Inner.__module__ = "biped_test"
    outer = Outer()
    outer.inner, outer.table = Inner(), {"a": collections.deque([1, 2])}
    sizes = container_sizes({"n": outer})
    assert sizes == {"n.inner.values": 3, "n.inner.array": 10, "n.table": 1,
                     "n.table['a']": 2}


@pytest.mark.slow
def test_nothing_the_nodes_hold_grows_per_tick(monkeypatch, domain):
    """2 steps, then 4: no container of the nodes grows by more than a few entries a step
    (the per-tick lists of before issue 13 grew by ~1200 entries: 2 steps of 600 ticks)."""
    short, r2 = _walk_and_measure(monkeypatch, domain, 2)
    long, r4 = _walk_and_measure(monkeypatch, domain, 4)
    ticks = (r4["sim_time_s"] - r2["sim_time_s"]) * 1000.0     # 1 kHz control
    assert ticks > 500                                         # the walks differ by ~1200 ticks
    allowance = PER_STEP_ALLOWANCE * (4 - 2)
    grew = {path: (short.get(path, 0), n) for path, n in long.items()
            if n > short.get(path, 0) + allowance}
    assert not grew, f"grew between 2 and 4 steps ({ticks:.0f} more ticks): {grew}"
    assert len(long) > 20                          # the measure saw the nodes' containers


def test_bench_walk_memory_refuses_a_bad_step_count():
    """Bad input: one line naming the field, before any child starts."""
    from biped_controller.app.bench.memory import bench_walk_memory
    from biped_planner.checks import FieldError

    lines = []
    with pytest.raises(FieldError, match="^walk_steps"):
        bench_walk_memory(0, print_fn=lines.append)
    assert lines == []


@pytest.mark.bench
@pytest.mark.slow
def test_bench_memory_walk_prints_its_figures(domain):
    """`biped bench memory --walk-steps N`'s contract: the demo walks N steps in a child, its
    VmRSS is sampled at every step, and the RSS after warm-up, at the end and the growth per
    1000 steps are printed (the values are benchmark figures, not checked here)."""
    from biped_controller.app.bench.memory import bench_walk_memory

    lines = []
    r = bench_walk_memory(3, domain_id=domain, print_fn=lines.append)
    text = "\n".join(lines)
    assert r["rc"] == 0, text
    assert [k for k, _ in r["samples"]] == [1, 2, 3], r["samples"]    # one sample a step
    assert r["warmup_step"] == 1 and r["end_step"] == 3              # half of a short walk
    for key in ("rss_warm_mib", "rss_end_mib", "peak_mib"):
        assert r[key] > 0, key
        assert f"{r[key]:.1f} MiB" in text, key
    assert np.isfinite(r["growth_mib_per_1000_steps"])
    assert f"{r['growth_mib_per_1000_steps']:.2f} MiB per 1000 steps" in text
