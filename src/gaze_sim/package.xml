<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gaze_sim</name>
  <version>0.1.0</version>
  <description>The iCub table-top world in pybullet on sim time: clock, eye camera and detections, gaze controller, arm option servers, trial control and score.</description>
  <maintainer email="dev@gaze-allocation.invalid">gaze-allocation developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>gaze_interfaces</exec_depend>
  <exec_depend>gaze_common</exec_depend>
  <exec_depend>perception</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
