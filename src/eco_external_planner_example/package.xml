<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eco_external_planner_example</name>
  <version>0.1.0</version>
  <description>An eco-driving planner as its own ROS 2 node, outside the bench: it knows only the topic contract (/vehicle/odom, /spat in eco_spat/1, /planning/external/trajectory) and imports nothing of the bench. The model for a planner in any language (planner.plugin: external).</description>
  <maintainer email="bench@eco-driving.invalid">Eco-driving test bench team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>


  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
