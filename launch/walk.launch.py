"""Walk the biped with the nodes as separate processes (full ROS 2 installs).

    ros2 launch biped_locomotion walk.launch.py [robot:=table1|NAME|FILE.yaml|FILE.urdf]
                                                [stride_m:=M] [period_s:=S] [mode:=phase-ct]
                                                [mass_scale:=1.0] [push_ns:=0.0] [push_time_s:=-1.0]
                                                [record:=false] [bag:=DIR] [namespace:=/robot1]
                                                [pace:=realtime|fast] [engine:=exact|mujoco]
                                                [impulse_model:=ideal|pulse]
                                                [max_zero_dynamics_eigenvalue:=0.0]
    ros2 launch biped_locomotion walk.launch.py --show-args     # each argument described

The arguments' defaults and descriptions come from the settings the nodes declare their
parameters from (docs/parameters.md), so they cannot drift. stride_m and period_s empty (the
default): the robot's own default gait. The plant runs in lockstep with the controller
(deterministic) and is the clock: the planner, the controller and the state publisher run on
its /clock (their default). The planner plans at start-up, and the plant starts from that plan.
pace (default realtime): the plant holds its sim time back to wall time; ``pace:=fast`` walks as
fast as the processes go (the same walk). engine (default exact): the plant's engine, the
project's exact hybrid model or MuJoCo (``engine:=mujoco``). impulse_model (default ideal): the
planner's switch impulses, in zero time or as torque pulses within the effort limit
(``impulse_model:=pulse``; the pulse's duration: the robot's default).
max_zero_dynamics_eigenvalue (default 0: no bound): the planner's stability margin, a bound on
(sigma+/sigma-)^2 (docs/planner.md; 0.6 makes the pulse gait walk with +-10 % of mass).
state_publisher_node publishes the robot's TF (/tf, /tf_static) from the plant's joint states,
contact and /robot_description, for RViz's RobotModel and Foxglove's 3D panel. With record
(the default: ``record:=false`` turns it off) recorder_node writes every topic of the robot to
the bag folder ``bag`` (default rosbag2_<date>-<time> in the working directory), its log times
on the same /clock. Unlike `biped demo`, launch cannot hold the
planner until the recorder listens: the latched plan is always in the bag, the planner's first
(volatile) biped/gait_response may not be.

namespace (e.g. /robot1) puts the robot's nodes and topics under it, its clock and TF too
(``-r /clock:=clock -r /tf:=tf -r /tf_static:=tf_static``, Nav2's multi-robot convention), so
several robots share a graph: one launch per robot. On this machine (no launch package),
`biped demo [--namespace NS]` runs the same nodes in one process and the recorder in a second.
"""
import re

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from biped_controller.control.config import ControllerConfig
from biped_controller.nodes.plant_node import PlantNodeSettings
from biped_controller.nodes.recorder_node import RecorderSettings
from biped_controller.sim.config import PlantConfig
from biped_planner.checks import ros_namespace
from biped_planner.gait import GaitSpec
from biped_planner.nodes.planner_node import PlannerNodeSettings
from biped_planner.ros.runtime import NAMESPACED_ABSOLUTE
from biped_planner.settings import setting_of, text_of

PACKAGE = "biped_locomotion"


def _from_setting(name, cls, field=None, default=None, note=""):
    """A launch argument described (and defaulted) by setting ``field`` of ``cls``."""
    s = setting_of(cls, field or name)
    bounds = s.bounds.text()
    return DeclareLaunchArgument(
        name, default_value=text_of(s.default) if default is None else default,
        description=s.doc + (f" [{bounds}]" if bounds else "") + note)


#: The arguments, in the order --show-args lists them.
ARGUMENTS = (
    _from_setting("robot", PlannerNodeSettings),
    _from_setting("stride_m", GaitSpec, default="",
                  note=f"; empty: the robot's default gait (Table 1: {GaitSpec.stride_m})"),
    _from_setting("period_s", GaitSpec, default="",
                  note=f"; empty: the robot's default gait (Table 1: {GaitSpec.period_s})"),
    _from_setting("mode", ControllerConfig),
    DeclareLaunchArgument("mass_scale", default_value="1.0", description=(
        "model mismatch: the plant's every link mass and inertia times this (the plant's "
        "mass_factors and inertia_factors; the controller keeps the nominal model) [> 0]")),
    _from_setting("push_ns", PlantConfig, "push_impulse_ns"),
    _from_setting("push_time_s", PlantConfig),
    DeclareLaunchArgument("record", default_value="true", description=(
        "record every topic of the robot to a bag (recorder_node) [true or false]")),
    _from_setting("bag", RecorderSettings, "output"),
    DeclareLaunchArgument("namespace", default_value="", description=(
        "put the robot's nodes and topics (its /clock and TF too) under this namespace, e.g. "
        "/robot1; empty: none")),
    _from_setting("pace", PlantNodeSettings),
    _from_setting("engine", PlantConfig),
    _from_setting("impulse_model", GaitSpec),
    _from_setting("max_zero_dynamics_eigenvalue", GaitSpec),
)


def _nodes(context):
    """The nodes, from the launch arguments' values (resolved: an empty one is not passed)."""
    value = {a.name: LaunchConfiguration(a.name).perform(context) for a in ARGUMENTS}
    namespace = ros_namespace("namespace", value["namespace"])
    common = {"package": PACKAGE, "output": "screen"}
    if namespace:                   # none given: launch's own (e.g. PushRosNamespace)
        common.update(namespace=namespace, remappings=[(n, n[1:]) for n in NAMESPACED_ABSOLUTE])
    robot = {"robot": value["robot"]}
    gait = {k: float(value[k]) for k in ("stride_m", "period_s") if value[k].strip()}
    factors = [float(value["mass_scale"])] * 5
    nodes = [
        Node(executable="planner_node", name="planner",
             parameters=[{**robot, **gait, "impulse_model": value["impulse_model"],
                          "max_zero_dynamics_eigenvalue":
                          float(value["max_zero_dynamics_eigenvalue"])}], **common),
        Node(executable="controller_node", name="controller",
             parameters=[{**robot, "mode": value["mode"]}], **common),
        Node(executable="plant_node", name="plant", parameters=[{
            **robot, "mass_factors": factors, "inertia_factors": factors,
            "push_impulse_ns": float(value["push_ns"]),
            "push_time_s": float(value["push_time_s"]), "pace": value["pace"],
            "engine": value["engine"]}], **common),
        Node(executable="state_publisher_node", name="state_publisher", **common),
    ]
    if value["record"].strip().lower() in ("true", "1", "yes"):
        # log times on the walk's sim time, as `ros2 bag record --use-sim-time`
        recorder = {"output": value["bag"], "use_sim_time": True}
        if namespace:
            recorder["regex"] = f"{re.escape(namespace)}/.*"      # this robot's topics only
        nodes.append(Node(executable="recorder_node", name="recorder", parameters=[recorder],
                          **common))
    return nodes


def generate_launch_description():
    """The arguments, then the nodes built from their values."""
    return LaunchDescription(list(ARGUMENTS) + [OpaqueFunction(function=_nodes)])
