<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eco_bringup</name>
  <version>0.1.0</version>
  <description>Test cards, the eco-run process supervisor, campaigns and the launch file.</description>
  <maintainer email="bench@eco-driving.invalid">Eco-driving test bench team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>eco_common</exec_depend>
  <exec_depend>spat_sim</exec_depend>
  <exec_depend>dbw_can_bridge</exec_depend>
  <exec_depend>eco_planner_pkg</exec_depend>
  <exec_depend>eco_control_pkg</exec_depend>
  <exec_depend>eco_bag</exec_depend>
  <exec_depend>eval_recorder</exec_depend>
  <exec_depend>eco_eval</exec_depend>
  <exec_depend>v2x_bridge</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rich</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- exec_depend (pip, no rosdep key, pinned in requirements.txt): mcap-ros2-support -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>std_srvs</test_depend>
  <test_depend>launch_pytest</test_depend>
  <!-- test_depend (pip, no rosdep key, pinned in requirements.txt): mcap -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
