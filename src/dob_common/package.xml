<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dob_common</name>
  <version>0.1.0</version>
  <description>The ROS-free core of the DOB stack (the paper's numbers, Q-filters, the observer bank, the signals, the arm of eq. (19) and the joint of eq. (20)) and the shared machinery of its nodes: declarative parameter tables and one way to start, compose and stop executables.</description>
  <maintainer email="dob@example.com">DOB control team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-control</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
