<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eco_bag</name>
  <version>0.1.0</version>
  <description>ROS-free rosbag2 MCAP library (no rclpy): write, read, check, recover; QoS YAML, message definitions, CDR.</description>
  <maintainer email="bench@eco-driving.invalid">Eco-driving test bench team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>eco_common</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- exec_depend (pip, no rosdep key, pinned in requirements.txt): lz4 mcap mcap-ros2-support zstandard -->

  <!-- the tests check the ROS-free readers against rclpy's serializer and real message types -->
  <test_depend>rclpy</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- test_depend (pip, no rosdep key, pinned in requirements.txt): rosbags -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
