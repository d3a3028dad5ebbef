"""
Every test in this folder needs rclpy: real nodes, a real executor, DDS over loopback.

They are marked ``ros``; ``make test`` runs them after the tests of the layers below, which run
with the ROS packages blocked.
"""
import pytest


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.parent.name == "nodes":
            item.add_marker(pytest.mark.ros)
