<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eco_common</name>
  <version>0.1.0</version>
  <description>The bench's shared ROS contract: topic names, QoS profiles, parameter declaration with descriptors, and the node entry-point pattern.</description>
  <maintainer email="bench@eco-driving.invalid">Eco-driving test bench team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
