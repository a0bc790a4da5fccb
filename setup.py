"""ament_python package biped_locomotion (also installable with pip).

Node executables are listed once, in NODE_EXECUTABLES: colcon installs them into
lib/biped_locomotion/ (setup.cfg), pip into <venv>/bin, and tools/link_executables.py
links every ``*_node`` entry point from there into <venv>/lib/biped_locomotion/.
"""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE_NAME = "biped_locomotion"

# ROS node executables ("name = module:function"); names must end in "_node".
NODE_EXECUTABLES = [
    "description_node = biped_planner.nodes.description_node:main",
    "planner_node = biped_planner.nodes.planner_node:main",
    "controller_node = biped_controller.nodes.controller_node:main",
    "plant_node = biped_controller.nodes.plant_node:main",
    "recorder_node = biped_controller.nodes.recorder_node:main",
    "replay_node = biped_controller.nodes.replay_node:main",
    "state_publisher_node = biped_planner.nodes.state_publisher_node:main",
]

CONSOLE_SCRIPTS = ["biped = biped_controller.app.cli:main"] + NODE_EXECUTABLES

_HERE = os.path.dirname(os.path.abspath(__file__))


def _files(pattern):
    """Files matching pattern (relative to this file), as relative paths."""
    return sorted(
        os.path.relpath(path, _HERE)
        for path in glob(os.path.join(_HERE, pattern))
        if os.path.isfile(path)
    )


def _data_files():
    data_files = [
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE_NAME]),
        ("share/" + PACKAGE_NAME, ["package.xml"]),
    ]
    launch_files = _files("launch/*.py")
    if launch_files:
        data_files.append(("share/" + PACKAGE_NAME + "/launch", launch_files))
    urdf_files = _files("biped_planner/model/data/*.urdf")
    if urdf_files:
        data_files.append(("share/" + PACKAGE_NAME + "/urdf", urdf_files))
    for folder, pattern in (("foxglove", "*.json"), ("rviz", "*.rviz")):   # the views of a walk
        views = _files(f"{folder}/{pattern}")
        if views:
            data_files.append(("share/" + PACKAGE_NAME + "/" + folder, views))
    robot_files = _files("biped_planner/model/data/robots/*.yaml")
    if robot_files:
        data_files.append(("share/" + PACKAGE_NAME + "/robots", robot_files))
    return data_files


setup(
    name=PACKAGE_NAME,
    version="0.1.0",
    description="Biped walking: Fourier-series gait planner and ROS 2 nodes",
    maintainer="Biped Locomotion Maintainers",
    maintainer_email="maintainer@biped-locomotion.org",
    license="Apache-2.0",
    python_requires=">=3.10",
    packages=find_packages(exclude=["test", "test.*", "tools", "tools.*"]),
    package_data={"biped_planner": ["model/data/*.urdf", "model/data/robots/*.yaml"]},
    include_package_data=False,
    data_files=_data_files(),
    # rclpy and the message packages come from the ROS install (or the ROS wheels in
    # the venv), not from here.
    install_requires=[
        "numpy",
        "casadi",
        "PyYAML",
        "mcap",
        "mcap-ros2-support",
        "matplotlib",
    ],
    # a robot given as a URDF is read with pinocchio's URDF parser, the plant's engine mujoco
    # is MuJoCo (each imported only then)
    extras_require={"urdf": ["pin"], "mujoco": ["mujoco==4.0.1"]},
    zip_safe=False,
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
