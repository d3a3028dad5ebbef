"""
Offline tools.

The monitor's core run over recordings (``analyze``), identification and thresholds
(``calibrate``), and the paper's scenarios run through the core.

Imports core, sim and io; never rclpy.
"""
