"""admt_ros: plants, controllers, recording and analysis reproducing five IJADMT papers.

Pure core (numpy/scipy only): ``admt_ros.core``, ``models``, ``control``, ``analysis``,
``bag``, ``synthesis``, ``reproduce``, ``sweep``. ROS 2 shell (rclpy): ``admt_ros.ros`` and
``admt_ros.harness``. The floors and what may import what: docs/architecture.md.
"""
__version__ = '0.1.0'
