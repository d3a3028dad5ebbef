"""
The monitor node's logic without ROS: joining readings by stamp, input checks, health.

Imports the core only; stamps and receive times are inputs, nothing here reads a clock.
"""
