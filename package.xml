<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rlses_ros</name>
  <version>0.1.0</version>
  <description>
    Extremum seeking as ROS 2 nodes: an ES controller with two interchangeable gradient
    estimators (the recursive-least-squares estimator of Zengin and Fidan, "Adaptive Extremum
    Seeking Using Recursive Least Squares", and the classical perturbation/demodulation
    estimator), simulated plants (static maps, first-order dynamic plants, the ABS wheel),
    MCAP recording and replay, and the rlses command-line tool.
  </description>
  <maintainer email="rlses-maintainers@example.com">rlses_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ament_python packages need no buildtool_depend. -->

  <!-- ROS packages (all from common_interfaces / rcl_interfaces; no custom messages). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- `ros2 launch rlses_ros <scenario>.launch.xml` (share/rlses_ros/launch/, XML frontend). -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <!-- System Python packages (rosdep keys from rosdistro's rosdep/python.yaml). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- Only `rlses plot` imports matplotlib (lazily); the nodes run without it. -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!--
    MCAP: rosdistro has no rosdep key for the `mcap` Python library (no `python3-mcap`, no
    `python3-mcap-pip`; Debian 12 has no python3-mcap package either), and an unknown key
    makes `rosdep install` fail. So it is not listed here: it is declared in setup.py
    (install_requires) and requirements.txt, and installed with pip:
        pip install mcap mcap-ros2-support
    If a key appears in rosdistro later, add e.g. <exec_depend>python3-mcap-pip</exec_depend>.
    The same holds for foxglove-sdk (the optional live view of rlses run, pip install
    foxglove-sdk).
  -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
