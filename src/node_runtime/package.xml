<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>node_runtime</name>
  <version>0.1.0</version>
  <description>The node runtime seam: rclpy where ROS 2 is installed, an rmw_zenoh-compatible embedded runtime over Zenoh where it is not.</description>
  <maintainer email="maintainers@epsac-heli.invalid">EPSAC helicopter maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>example_interfaces</exec_depend>
  <exec_depend>rosidl_runtime_py</exec_depend>
  <exec_depend>heli_contract</exec_depend>
  <!-- eclipse-zenoh, rosbags: no rosdep keys; installed with pip (only needed without rclpy). -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
