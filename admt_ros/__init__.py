"""admt_ros: plants, controllers, recording and analysis reproducing five IJADMT papers.

Pure core (numpy/scipy only): ``admt_ros.core``, ``models``, ``control``, ``analysis``,
``synthesis``, ``bag``. ROS 2 shell (rclpy): ``admt_ros.ros`` and ``admt_ros.harness``.
"""
__version__ = '0.1.0'
