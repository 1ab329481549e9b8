<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>spat_sim</name>
  <version>0.1.0</version>
  <description>Signal plan model, actuated red extension, V2X degradation and the SPaT generator; publishes /spat (eco_spat/1, codec in eco_common.spat_codec).</description>
  <maintainer email="bench@eco-driving.invalid">Eco-driving test bench team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>eco_common</exec_depend>
  <exec_depend>v2x_bridge</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- optional, imported where a SUMO simulation starts (make setup-sumo; pinned in
       requirements-sumo.txt): libsumo, eclipse-sumo -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
