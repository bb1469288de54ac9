<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>heli_sim</name>
  <version>0.1.0</version>
  <description>Nonlinear 2-DOF helicopter plant (paper eqs 13-14, Table I): model, trim, linearisation and the simulator node.</description>
  <maintainer email="maintainers@epsac-heli.invalid">EPSAC helicopter maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>heli_contract</exec_depend>
  <exec_depend>heli_nodes</exec_depend>
  <exec_depend>node_runtime</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
