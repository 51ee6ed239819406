"""The ``ros2`` robot backend: the Robot protocol over ROS 2 topics, and the simulated TIAGo
served over ROS 2 (``placing-bt serve-ros2``). docs/ROS2.md lists every topic, type and QoS.

Only this package imports rclpy; ``placing_ros2.ros`` prepares the environment for it.
"""
