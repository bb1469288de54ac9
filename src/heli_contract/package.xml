<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>heli_contract</name>
  <version>0.1.0</version>
  <description>The graph contract (topics, message types, units, QoS, diagnostics encoding), the controller interface, the paper's printed constants and the shared value checks; no middleware.</description>
  <maintainer email="maintainers@epsac-heli.invalid">EPSAC helicopter maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
