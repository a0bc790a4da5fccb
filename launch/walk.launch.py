"""Walk the biped with the three nodes as separate processes (full ROS 2 installs).

    ros2 launch biped_locomotion walk.launch.py [robot:=table1|NAME|FILE.yaml]
                                                [stride_m:=M] [period_s:=S] [mode:=phase-ct]
                                                [mass_scale:=1.0] [push_ns:=0.0] [push_time_s:=-1.0]
                                                [record:=true] [bag:=DIR]

The plant runs in lockstep with the controller (deterministic); the planner plans the default
gait (GaitSpec's stride and period unless given) at start-up, and the plant starts from that
plan. With record (default) recorder_node writes every topic to the bag folder ``bag``
(default rosbag2_<date>-<time> in the working directory). Unlike `biped demo`, launch cannot
hold the planner until the recorder listens: the latched plan is always in the bag, the
planner's first (volatile) /biped/gait_response may not be. On this machine (no launch
package), `biped demo` runs the same nodes in one process and the recorder in a second.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from biped_controller.control.config import ControllerConfig
from biped_planner.gait import GaitSpec
from biped_planner.model.params import DEFAULT_ROBOT


def generate_launch_description():
    """The three nodes and the recorder, with the gait and controller defaults of the code."""
    arg = LaunchConfiguration
    gait = GaitSpec()
    args = [DeclareLaunchArgument("robot", default_value=DEFAULT_ROBOT),
            DeclareLaunchArgument("stride_m", default_value=str(gait.stride_m)),
            DeclareLaunchArgument("period_s", default_value=str(gait.period_s)),
            DeclareLaunchArgument("mode", default_value=ControllerConfig.mode),
            DeclareLaunchArgument("mass_scale", default_value="1.0"),
            DeclareLaunchArgument("push_ns", default_value="0.0"),
            DeclareLaunchArgument("push_time_s", default_value="-1.0"),
            DeclareLaunchArgument("record", default_value="true"),
            DeclareLaunchArgument("bag", default_value="")]
    factors = PythonExpression(["[float(", arg("mass_scale"), ")] * 5"])
    robot = ParameterValue(arg("robot"), value_type=str)
    return LaunchDescription(args + [
        Node(package="biped_locomotion", executable="planner_node", name="planner", output="screen",
             parameters=[{"use_sim_time": True, "stride_m": arg("stride_m"),
                          "period_s": arg("period_s"), "robot": robot}]),
        Node(package="biped_locomotion", executable="controller_node", name="controller",
             output="screen", parameters=[{"mode": arg("mode"), "robot": robot}]),
        Node(package="biped_locomotion", executable="plant_node", name="plant", output="screen",
             parameters=[{"mass_factors": factors, "inertia_factors": factors, "robot": robot,
                          "push_impulse_ns": arg("push_ns"), "push_time_s": arg("push_time_s")}]),
        Node(package="biped_locomotion", executable="recorder_node", name="recorder",
             output="screen",
             # "" stays a string
             parameters=[{"output": ParameterValue(arg("bag"), value_type=str)}],
             condition=IfCondition(arg("record"))),
    ])
