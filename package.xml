<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>elm_footstep</name>
  <version>0.1.0</version>
  <description>
    Learned foothold control for the StarlETH quadruped: OP-ELM state-to-foothold networks trained
    from disturbed trajectory optimisations, a MuJoCo simulation bridge with the onboard trot
    controller, and the ROS 2 nodes that run them (after Hwangbo et al., "Direct State-to-Action
    Mapping for High DOF Robots Using ELM").
  </description>
  <maintainer email="maintainers@elm-footstep.dev">elm_footstep maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <!-- Every module the package imports (test/e2e/test_package_xml.py checks it): ROS packages by
       name, Python libraries by their rosdep key. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- /tf on a full ROS install (frames.py publishes it only where tf2_msgs imports) -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the .msg parser of bags/cdr.py -->
  <exec_depend>rosidl_adapter</exec_depend>
  <!-- launch/starleth.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-defusedxml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-imageio</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- No rosdep keys (ros/rosdistro rosdep/python.yaml, 2026-08): mujoco, mcap, mcap-ros2-support, cma,
       dask, distributed, quadprog, threadpoolctl, imageio-ffmpeg, zstandard, lz4 (bag compression),
       foxglove-sdk (the viewer extra). They come from PyPI into a venv beside the system's rclpy, at
       the versions of constraints.txt: docs/ros_install.md. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
