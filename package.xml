<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cfgstts_ros</name>
  <version>0.1.0</version>
  <description>
    A live virtual gearbox: a 44-DOF nonlinear lumped-parameter model of a concentric
    face gear split-torque transmission (CFGSTTS), stepped in real time by an rclpy node
    that takes torque and speed commands and publishes contact forces, dynamic
    transmission errors and load-sharing coefficients, records MCAP and mirrors to Rerun.
  </description>
  <maintainer email="cfgstts-ros@example.com">cfgstts_ros team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- numba, mcap, zstandard and rerun-sdk have no rosdep keys everywhere:
       they come from pip (requirements.txt), see README "From a ROS 2 Jazzy install". -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
