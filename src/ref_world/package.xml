<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ref_world</name>
  <version>0.1.0</version>
  <description>The reference world without pybullet: the table, objects and containers as analytic shapes, the options as timed motions with the paper's durations, a camera that projects the shapes with OpenCV, ground truth; run behind gaze_sim's node with world:=reference.</description>
  <maintainer email="dev@gaze-allocation.invalid">gaze-allocation developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>gaze_common</exec_depend>
  <exec_depend>perception</exec_depend>
  <exec_depend>gaze_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
