"""
The numeric core.

Parameters, filters, constraints, evaluation, detector and the per-joint pipeline
:class:`~sea_diagnostics.core.monitor.JointMonitor`.

Imports numpy and scipy only, and nothing else of the package; takes time as an input.
"""
