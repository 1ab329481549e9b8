<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eval_recorder</name>
  <version>0.1.0</version>
  <description>The recorder node (every topic to a rosbag2-compatible MCAP, CAN trace) and the replay node.</description>
  <maintainer email="bench@eco-driving.invalid">Eco-driving test bench team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>eco_common</exec_depend>
  <exec_depend>eco_bag</exec_depend>
  <exec_depend>dbw_can_bridge</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <!-- test_depend (pip, no rosdep key, pinned in requirements.txt): mcap mcap-ros2-support rosbags -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
