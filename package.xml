<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aftdo_ros</name>
  <version>0.1.0</version>
  <description>
    Fault-tolerant quadrotor control research: an adaptive finite-time disturbance
    observer (AFTDO) with finite-time sliding-mode position and attitude control,
    SMC/ADRC/PID baselines, topic-level fault injection, MCAP recording and
    offline comparison from bags.
  </description>
  <maintainer email="aftdo-ros@users.noreply.invalid">aftdo_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- mcap-ros2-support is a pip rule in rosdep; it brings the mcap reader and writer -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- `aftdo campaign` (setup.py extra "campaign") -->
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-bokeh-pip</exec_depend>
  <!--
    No rosdep key (rosdistro rosdep/*.yaml, checked 2026-08): pyarrow (Parquet
    export and campaign results), dask and distributed (`aftdo campaign`),
    rotorpy (peer simulator of `aftdo bench sim`). Install them with pip:
    `pip install "aftdo_ros[campaign,bench]"` or `pip install pyarrow dask distributed`.
    Every command that needs one of them says so when it is missing.
  -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
