<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>exo_teleop</name>
  <version>0.1.0</version>
  <description>
    Control software of a 4-DoF Bowden-cable haptic exoskeleton used as the leader arm of a
    bilateral teleoperation system: MIT-mode CAN motor driver, ATI Net F/T driver, momentum
    observer, PD / PD + friction / adaptive RBF controllers, admittance reference, mock hardware.
  </description>
  <maintainer email="dev@exo-teleop.local">exo_teleop developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- MCAP bags and the compression libraries the writer and reader load by name -->
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <!-- the live view (exo-teleop view): the Rerun SDK and its viewer, from PyPI -->
  <exec_depend>python3-rerun-sdk-pip</exec_depend>
  <!-- the teleoperation link across networks (exo_teleop/link): Zenoh from PyPI and its
       certificates -->
  <exec_depend>python3-eclipse-zenoh-pip</exec_depend>
  <exec_depend>python3-cryptography</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-pytest-rerunfailures</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
