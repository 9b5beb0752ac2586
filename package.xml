<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ssmr_stabilizer</name>
  <version>0.1.0</version>
  <description>
    Practical time-varying oscillator stabilizer of Kozlowski and Pazderski for a
    skid-steering mobile robot (MiniTracker 4WD), with a simulator of the robot, an
    offline experiment runner, an MCAP recorder and bag tools.
  </description>
  <maintainer email="ssmr-stabilizer@example.com">ssmr_stabilizer maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <!-- the managed controller: rclpy.lifecycle -->
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- /tf of the simulator; imported optionally (not on PyPI, so not in the venv) -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- the launch files -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- foxglove-sdk (the live view, only when a foxglove port is given),
       rosbags and mcap (the recorder and ssmr_bag), and dask[distributed], pyarrow and optuna
       (sweeps and ssmr_tune, imported only there) come from PyPI: pip install -r
       requirements.txt; we know of no rosdep keys for them at the pinned versions. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
