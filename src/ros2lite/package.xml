<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ros2lite</name>
  <version>0.1.0</version>
  <description>The everyday ros2 graph verbs (node, topic, service, interface, param) and MCAP bags from the shell, without ros2cli.</description>
  <maintainer email="dev@gaze-allocation.invalid">gaze-allocation developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>gaze_common</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
