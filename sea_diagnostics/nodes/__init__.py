"""The ROS 2 shell: rclpy nodes that translate between ROS messages and the core."""
