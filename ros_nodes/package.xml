<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aisra_ros</name>
  <version>0.1.0</version>
  <description>
    AISRA's inference node: LaserScan in, the ONNX driving policy's class as a safe velocity
    on cmd_vel out (stop zone, scan watchdog, enable service, diagnostics).
  </description>
  <maintainer email="aisra@example.org">AISRA developers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- rviz2 only for the launch file's rviz:=true: not a dependency, so a headless robot needs
       no GUI; install it where RViz runs (ros-<distro>-rviz2). -->
  <exec_depend>python3-numpy</exec_depend>
  <!-- onnxruntime has no rosdep key on every platform: install it with pip (on a Jetson,
       NVIDIA's onnxruntime-gpu wheel for its JetPack). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
