<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>snake_shape_ros</name>
  <version>0.1.0</version>
  <description>Shape control of a passive-wheeled snake robot that holds its head still
    (Tanaka and Tanaka): a ROS-free core, a controller node with a ChangeShape action,
    a pybullet bridge and a Dynamixel MX-106 driver.</description>
  <maintainer email="snake-shape-ros@example.com">snake_shape_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every import of snake_shape_ros/, sim_bridge/ and launch/ has a rosdep key here or a pip
       step in the README (test/test_package_xml.py checks it): numba has no rosdep key for
       Ubuntu 24.04, pybullet only a pip key (the simulation, not needed on the robot PC). -->
  <depend>rclpy</depend>
  <depend>builtin_interfaces</depend>
  <depend>rcl_interfaces</depend>
  <depend>action_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>snake_shape_interfaces</depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>dynamixel_sdk</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-pybullet-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
