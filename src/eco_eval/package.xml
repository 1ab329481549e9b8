<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eco_eval</name>
  <version>0.1.0</version>
  <description>Offline evaluation of recorded runs (U, R, G, RMSE, reports and plots; the benchmark J^B from the stop-and-go plugin) and open-loop re-planning of a recorded drive.</description>
  <maintainer email="bench@eco-driving.invalid">Eco-driving test bench team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>eco_common</exec_depend>
  <exec_depend>eco_bag</exec_depend>
  <exec_depend>eco_planner_pkg</exec_depend>
  <exec_depend>eval_recorder</exec_depend>
  <exec_depend>v2x_bridge</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
