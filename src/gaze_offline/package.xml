<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gaze_offline</name>
  <version>0.1.0</version>
  <description>Offline work on the simulator: SMDP Q-learning of the arm policies (learn_policy) and calibration of the observation model (calibrate_obsmodel). Never needed at run time.</description>
  <maintainer email="dev@gaze-allocation.invalid">gaze-allocation developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>gaze_common</exec_depend>
  <exec_depend>gaze_sim</exec_depend>
  <exec_depend>arm_executive</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
