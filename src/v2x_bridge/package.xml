<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>v2x_bridge</name>
  <version>0.1.0</version>
  <description>Standard SPaT from an on-board unit over UDP (ETSI SPATEM; SAE J2735 where its ASN.1 is supplied) into eco_spat/1 on /spat, with the RSU emulator's encoder.</description>
  <maintainer email="bench@eco-driving.invalid">Eco-driving test bench team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>eco_common</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <!-- exec_depend (pip, no rosdep key, pinned in requirements.txt): pycrate -->
  <!-- exec_depend optional (pip, no rosdep key, pinned in requirements.txt): asn1tools -->

  <test_depend>python3-pytest</test_depend>
  <!-- test_depend (pip, no rosdep key, pinned in requirements.txt): atheris -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
