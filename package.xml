<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>biped_locomotion</name>
  <version>0.1.0</version>
  <description>Biped walking (Tsujita, Tsuchiya and Kawano 1999): gait planner, controller, simulated plant, recorder and replay nodes.</description>
  <maintainer email="maintainer@biped-locomotion.org">Biped Locomotion Maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>biped_msgs</exec_depend>
  <!-- biped demo --domain-id auto -->
  <exec_depend>domain_coordinator</exec_depend>
  <!-- Python libraries with rosdep keys (setup.py's install_requires) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pinocchio's URDF reader, for a robot given as a URDF (biped_planner/model/urdf_read.py) -->
  <exec_depend>pinocchio</exec_depend>
  <!-- casadi, mcap and mcap-ros2-support have no rosdep key, nor has mujoco (the plant's
       second engine, engine: mujoco; imported only then): the README's "On a full ROS 2
       install" says how to install them with pip -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
