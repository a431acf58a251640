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

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
