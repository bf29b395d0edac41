<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dob_common</name>
  <version>0.1.0</version>
  <description>Shared machinery of the DOB stack's nodes: declarative parameter tables (declaration with ranges, validation, README tables) and one way to start and stop an executable (signals, one-line refusals).</description>
  <maintainer email="dob@example.com">DOB control team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
