"""Model-based sensor diagnostics for joints driven by series elastic actuators.

The modules of this package outside ``nodes/`` are the numeric core: they import numpy and
scipy, never rclpy, and take time as an input.
"""
__version__ = "0.1.0"
