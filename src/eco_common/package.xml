<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eco_common</name>
  <version>0.1.0</version>
  <description>The bench's shared vehicle-side vocabulary: topic names and QoS, parameter declaration, the node entry point, the Trajectory/EgoState types and plan message conversion, the eco_spat/1 SPaT codec, and the fuel and utility model.</description>
  <maintainer email="bench@eco-driving.invalid">Eco-driving test bench team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
