<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>experiments</name>
  <version>0.1.0</version>
  <description>Scenarios, deterministic runs recorded to rosbag2/MCAP, metrics, figures and the paper reproduction.</description>
  <maintainer email="maintainers@epsac-heli.invalid">EPSAC helicopter maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>heli_contract</exec_depend>
  <exec_depend>heli_nodes</exec_depend>
  <exec_depend>heli_sim</exec_depend>
  <exec_depend>epsac_controller</exec_depend>
  <exec_depend>lqr_controller</exec_depend>
  <exec_depend>heli_nodes</exec_depend>
  <exec_depend>node_runtime</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- rosbags, mcap, mcap-ros2-support: no rosdep keys; installed with pip. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
