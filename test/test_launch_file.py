"""launch/walk.launch.py, checked without the launch package (not installable here): stand-ins
for the launch API record what the file builds and resolve its arguments as launch would;
then every executable must be one the package installs, every parameter one its node
declares, with a value of the declared type; every argument is described."""
import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


class _Recorded:
    """Stand-in for a launch class: keeps what it was built with."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class DeclareLaunchArgument(_Recorded):
    @property
    def name(self):
        return self.args[0]


class LaunchConfiguration(_Recorded):
    def perform(self, context):
        return context[self.args[0]]


STUBS = {"launch": {"LaunchDescription": _Recorded},
         "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument,
                            "OpaqueFunction": _Recorded},
         "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
         "launch_ros": {}, "launch_ros.actions": {"Node": _Recorded}}


def _launch(monkeypatch, **arguments):
    """(declared arguments, nodes built with the defaults overridden by ``arguments``)."""
    for name, classes in STUBS.items():
        mod = types.ModuleType(name)
        for cls_name, base in classes.items():
            setattr(mod, cls_name, type(cls_name, (base,), {}))
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("walk_launch", ROOT / "launch" / "walk.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    entities = module.generate_launch_description().args[0]
    declared = [e for e in entities if type(e).__name__ == "DeclareLaunchArgument"]
    opaque = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    assert len(opaque) == 1
    context = {a.name: a.kwargs["default_value"] for a in declared}
    assert set(arguments) <= set(context), set(arguments) - set(context)
    context.update(arguments)
    return declared, opaque[0].kwargs["function"](context)


def test_every_launch_argument_is_described_with_the_settings_default(monkeypatch):
    """--show-args prints a description for each argument (it said "no description given" for
    all 8); the defaults are the settings' own."""
    from biped_controller.control.config import ControllerConfig
    from biped_controller.sim.config import PlantConfig
    from biped_planner.model.params import DEFAULT_ROBOT

    declared, _ = _launch(monkeypatch)
    by_name = {a.name: a.kwargs for a in declared}
    assert {"robot", "stride_m", "period_s", "mode", "namespace", "record", "bag"} <= \
        set(by_name)
    assert all(len(k.get("description", "")) > 10 for k in by_name.values()), by_name
    assert by_name["robot"]["default_value"] == DEFAULT_ROBOT
    assert by_name["mode"]["default_value"] == ControllerConfig.mode
    assert "one of" in by_name["mode"]["description"]
    assert float(by_name["push_time_s"]["default_value"]) == PlantConfig.push_time_s
    assert by_name["stride_m"]["default_value"] == ""                 # the robot's own gait
    from biped_controller.nodes.plant_node import PlantNodeSettings

    assert by_name["pace"]["default_value"] == PlantNodeSettings.pace == "realtime"
    assert "one of fast, realtime" in by_name["pace"]["description"]
    assert by_name["engine"]["default_value"] == PlantConfig.engine == "exact"
    assert "one of exact, mujoco" in by_name["engine"]["description"]
    from biped_planner.gait import GaitSpec

    assert by_name["impulse_model"]["default_value"] == GaitSpec.impulse_model == "ideal"
    assert "one of ideal, pulse" in by_name["impulse_model"]["description"]


def _check_parameters(nodes, ros, tmp_path, monkeypatch):
    """Each node's parameters, given to the node class itself: declared, of their type."""
    from rclpy.parameter import Parameter

    from biped_controller.nodes.controller_node import ControllerNode
    from biped_controller.nodes.plant_node import PlantNode
    from biped_controller.nodes.recorder_node import RecorderNode
    from biped_planner.nodes.planner_node import PlannerNode
    from biped_planner.nodes.state_publisher_node import StatePublisherNode

    classes = {"planner_node": PlannerNode, "controller_node": ControllerNode,
               "plant_node": PlantNode, "recorder_node": RecorderNode,
               "state_publisher_node": StatePublisherNode}
    monkeypatch.chdir(tmp_path)                                    # the recorder's default bags
    for n in nodes:
        params = {k: v for d in n.kwargs.get("parameters", []) for k, v in d.items()}
        if n.kwargs["executable"] == "recorder_node":   # as `ros2 bag record --use-sim-time`
            assert params.get("use_sim_time") is True, params
        else:
            assert "use_sim_time" not in params                    # the nodes' default does it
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


def test_launch_file_starts_installed_nodes_with_declared_parameters(monkeypatch, tmp_path, ros,
                                                                     node_executables):
    _, nodes = _launch(monkeypatch)
    assert {n.kwargs["executable"] for n in nodes} == {"planner_node", "controller_node",
                                                      "plant_node", "state_publisher_node",
                                                      "recorder_node"}
    assert {n.kwargs["executable"] for n in nodes} <= set(node_executables)
    assert all(n.kwargs["package"] == "biped_locomotion" for n in nodes)
    assert not any("namespace" in n.kwargs or "remappings" in n.kwargs for n in nodes)
    planner = next(n for n in nodes if n.kwargs["executable"] == "planner_node")
    assert "stride_m" not in planner.kwargs["parameters"][0]       # the robot's default gait
    _check_parameters(nodes, ros, tmp_path, monkeypatch)
    plant = next(n for n in nodes if n.kwargs["executable"] == "plant_node")
    assert plant.kwargs["parameters"][0]["engine"] == "exact"
    _, nodes = _launch(monkeypatch, record="false")
    assert "recorder_node" not in {n.kwargs["executable"] for n in nodes}


def test_launch_engine_reaches_the_plant(monkeypatch, tmp_path, ros):
    """engine:=mujoco is the plant node's engine parameter (and the plant it builds)."""
    from rclpy.parameter import Parameter

    from biped_controller.nodes.plant_node import PlantNode
    from biped_controller.sim.mujoco_engine import MujocoPlant

    _, nodes = _launch(monkeypatch, engine="mujoco", impulse_model="pulse", record="false")
    plant = next(n for n in nodes if n.kwargs["executable"] == "plant_node")
    assert plant.kwargs["parameters"][0]["engine"] == "mujoco"
    planner = next(n for n in nodes if n.kwargs["executable"] == "planner_node")
    assert planner.kwargs["parameters"][0]["impulse_model"] == "pulse"
    assert planner.kwargs["parameters"][0]["max_zero_dynamics_eigenvalue"] == 0.0
    _check_parameters(nodes, ros, tmp_path, monkeypatch)
    node = PlantNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in plant.kwargs["parameters"][0].items()])
    try:
        assert isinstance(node.plant, MujocoPlant)
    finally:
        node.destroy_node()


def test_launch_namespace_moves_the_robot_with_its_clock_and_tf(monkeypatch, tmp_path, ros):
    """namespace:=robot1 puts every node under /robot1 with the Nav2 remaps; the recorder
    records that robot's topics only."""
    _, nodes = _launch(monkeypatch, namespace="robot1", stride_m="0.24")
    assert all(n.kwargs["namespace"] == "/robot1" for n in nodes)
    assert all(sorted(n.kwargs["remappings"]) == [("/clock", "clock"), ("/tf", "tf"),
                                                  ("/tf_static", "tf_static")] for n in nodes)
    planner = next(n for n in nodes if n.kwargs["executable"] == "planner_node")
    assert planner.kwargs["parameters"][0]["stride_m"] == 0.24
    recorder = next(n for n in nodes if n.kwargs["executable"] == "recorder_node")
    regex = recorder.kwargs["parameters"][0]["regex"]
    assert re.fullmatch(regex, "/robot1/joint_states") and re.fullmatch(regex, "/robot1/clock")
    assert not re.fullmatch(regex, "/robot2/joint_states") and not re.fullmatch(regex, "/clock")
    _check_parameters(nodes, ros, tmp_path, monkeypatch)
