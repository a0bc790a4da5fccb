"""launch/walk.launch.py, checked without the launch package (not installable here): stand-ins
for the launch API record what the file builds; then every executable must be one the package
installs, and every parameter one its node declares, with a value of the declared type."""
import importlib.util
import sys
import types
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


class _Recorded:
    """Stand-in for a launch class: keeps what it was built with."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


STUBS = {"launch": ["LaunchDescription"], "launch.actions": ["DeclareLaunchArgument"],
         "launch.conditions": ["IfCondition"],
         "launch.substitutions": ["LaunchConfiguration", "PythonExpression"],
         "launch_ros": [], "launch_ros.actions": ["Node"],
         "launch_ros.parameter_descriptions": ["ParameterValue"]}


def _load_launch_description(monkeypatch):
    for name, classes in STUBS.items():
        mod = types.ModuleType(name)
        for cls in classes:
            setattr(mod, cls, type(cls, (_Recorded,), {}))
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("walk_launch", ROOT / "launch" / "walk.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _resolve(value, defaults):
    """A parameter value as launch_ros would pass it with the default launch arguments."""
    kind = type(value).__name__
    if kind == "LaunchConfiguration":
        return yaml.safe_load(defaults[value.args[0]])          # launch_ros guesses the type
    if kind == "PythonExpression":
        text = "".join(p if isinstance(p, str) else defaults[p.args[0]] for p in value.args[0])
        return eval(text)                                        # noqa: S307 - the file's own expression
    if kind == "ParameterValue":
        inner = value.args[0]
        text = defaults[inner.args[0]] if type(inner).__name__ == "LaunchConfiguration" else inner
        return value.kwargs["value_type"](text)
    return value


def test_launch_file_starts_installed_nodes_with_declared_parameters(monkeypatch, tmp_path, ros,
                                                                     node_executables):
    from rclpy.parameter import Parameter

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_controller.nodes.plant_node import PlantNode
    from biped_controller.nodes.recorder_node import RecorderNode
    from biped_planner.nodes.planner_node import PlannerNode

    ld = _load_launch_description(monkeypatch)
    entities = ld.args[0]
    defaults = {e.args[0]: e.kwargs["default_value"] for e in entities
                if type(e).__name__ == "DeclareLaunchArgument"}
    nodes = [e for e in entities if type(e).__name__ == "Node"]
    assert {n.kwargs["executable"] for n in nodes} == {"planner_node", "controller_node",
                                                      "plant_node", "recorder_node"}
    assert {n.kwargs["executable"] for n in nodes} <= set(node_executables)
    assert all(n.kwargs["package"] == "biped_locomotion" for n in nodes)
    recorder = next(n for n in nodes if n.kwargs["executable"] == "recorder_node")
    cond = recorder.kwargs["condition"]
    assert type(cond).__name__ == "IfCondition" and cond.args[0].args[0] == "record"
    assert defaults["record"] == "true"                            # every topic recorded by default

    classes = {"planner_node": PlannerNode, "controller_node": ControllerNode,
               "plant_node": PlantNode, "recorder_node": RecorderNode}
    monkeypatch.chdir(tmp_path)                                    # the recorder's default bags
    for n in nodes:
        params = {k: _resolve(v, defaults)
                  for d in n.kwargs.get("parameters", []) for k, v in d.items()}
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        if n.kwargs["executable"] == "planner_node":
            overrides.append(Parameter("plan_at_startup", value=False))   # no solve in this test
        node = classes[n.kwargs["executable"]](context=ros.context, parameter_overrides=overrides)
        try:
            for k, v in params.items():
                assert node.has_parameter(k), f"{n.kwargs['executable']}: {k} is not declared"
                got = node.get_parameter(k).value
                assert (list(got) if isinstance(v, list) else got) == pytest.approx(v) \
                    if not isinstance(v, str) else got == v, (k, got, v)
        finally:
            node.destroy_node()
