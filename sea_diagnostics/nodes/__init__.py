"""
The ROS 2 shell: the only modules that import rclpy.

They translate between ROS messages and parameters and the core; no physics or signal
processing lives here.
"""
