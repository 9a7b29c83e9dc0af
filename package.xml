<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_mpc_ros</name>
  <!-- The package's one version: setup.py and the quad-mpc CLI read it from here. -->
  <version>0.2.0</version>
  <description>Learned-weight (FALA) dual-mode MPC guidance for a quadcopter: nonlinear plant simulator,
    MPC guidance and FALA tuner nodes, MCAP logging and replay, and a ROS-free core library.</description>
  <!-- Placeholder maintainer: whoever releases this package puts their name and e-mail here
       (bloom and the ROS build farm send release and build mail to this address). -->
  <maintainer email="maintainer@example.com">quad_mpc_ros maintainers (placeholder: set in package.xml)</maintainer>
  <license>Apache-2.0</license>

  <!-- Placeholders as well: OWNER is the account that publishes the repository. setup.py
       reads the maintainer and these URLs from here, so this file is the one place to set them. -->
  <url type="repository">https://github.com/OWNER/quad_mpc_ros</url>
  <url type="bugtracker">https://github.com/OWNER/quad_mpc_ros/issues</url>

  <!-- Only keys that rosdep resolves (ROS packages and rosdistro's rosdep/python.yaml).
       Python packages with no rosdep key (osqp >= 1.0, daqp, mcap, mcap-ros2-support, cma,
       optuna, ...) are listed in requirements-pip-only.txt and installed with pip: see
       docs/ros-install.md. test/test_package.py checks that every import is in one or the other. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <!-- rosbags: an independent MCAP and CDR reader the tests compare this package's against -->
  <test_depend>python3-rosbags-pip</test_depend>
  <!-- validates this file in the tests, as colcon, rosdep and bloom read it -->
  <test_depend>python3-catkin-pkg-modules</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
