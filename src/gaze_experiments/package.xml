<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gaze_experiments</name>
  <version>0.1.0</version>
  <description>Trials and experiments of the gaze graph: trial client, resumable sweeps, statistics and the reproduction of the paper's Fig. 3.</description>
  <maintainer email="dev@gaze-allocation.invalid">gaze-allocation developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>gaze_interfaces</exec_depend>
  <exec_depend>gaze_common</exec_depend>
  <exec_depend>perception</exec_depend>
  <exec_depend>gaze_sim</exec_depend>
  <exec_depend>visual_memory</exec_depend>
  <exec_depend>gaze_controller</exec_depend>
  <exec_depend>arm_executive</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
