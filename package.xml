<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>stickslip_ros</name>
  <version>0.1.0</version>
  <description>
    A friction test rig as a virtual ROS 2 device: the exact hybrid stick-slip model of
    "Stick-slip instability of decelerative sliding" (two-mass rig, friction laws I-IV),
    a rig node, MCAP session recording and replay, and the paper's studies.
  </description>
  <maintainer email="maintainer@example.com">stickslip_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- The minimum versions are the oldest the code is tested with: Ubuntu 24.04's numpy and
       scipy and the oldest numba built for its Python 3.12 (.ci/ros_route runs the ROS-free
       tests on them, requirements-ros-route.txt), and rich as Ubuntu 24.04 ships it. -->
  <exec_depend version_gte="1.26.4">python3-numpy</exec_depend>
  <exec_depend version_gte="1.11.4">python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend version_gte="13.7.1">python3-rich</exec_depend>
  <!-- numba: the core's compiled phase kernel; without it (or with a numba that cannot
       compile, as STICKSLIP_NO_KERNEL=1 simulates) the core runs its numpy path, same events. -->
  <exec_depend version_gte="0.59.1">python3-numba</exec_depend>
  <!-- No rosdep key (checked against rosdistro's rosdep/python.yaml): mcap and
       mcap-ros2-support (run), mpmath (test). On a ROS machine install them with pip into a venv
       that sees the system site packages (README.md, the ROS route), at requirements.txt's pins:
       pip install mcap==1.6.0 mcap-ros2-support==0.6.0 mpmath==1.4.1 -->
  <!-- No rosdep key either: foxglove-sdk (run: the Foxglove server of the rig node and of
       the replay's Foxglove option). websockets (test: the tests' Foxglove client) is used
       through its sync client with legacy=True (websockets 17.1 or later), newer than
       Ubuntu 24.04's python3-websockets. With pip at the pinned versions:
       pip install foxglove-sdk==0.30.3 websockets==17.4 -->
  <!-- No rosdep key either for dask and distributed (stickslip sweep scheduler=..., a Dask
       cluster; checked against rosdep/python.yaml, which has neither python3-dask nor
       python3-distributed). Install them with pip at the versions of requirements.txt:
       pip install dask==2026.11.0 distributed==2026.11.0 -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <!-- test/test_package_layout.py also needs colcon (colcon-common-extensions): a developer
       tool that every ROS 2 machine has, so it is listed in requirements.txt only. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
