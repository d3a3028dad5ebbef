<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sea_diagnostics</name>
  <version>0.1.0</version>
  <description>Model-based sensor diagnostics for joints driven by series elastic actuators: torsional spring, joint dynamics and electrical motor constraints checked sample by sample, with a faultable SEA joint simulator.</description>
  <maintainer email="maintainers@sea-diagnostics.invalid">sea_diagnostics maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- The compiled streaming step uses numba when it is installed (Ubuntu's python3-numba, or
       `pip install numba`); without it the monitor gives the same answers, slower (README). -->
  <!-- Recordings (MCAP) also need the PyPI packages mcap and mcap-ros2-support, which have no
       rosdep key: `pip install mcap mcap-ros2-support` (README, "On a ROS 2 Jazzy install"). -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
