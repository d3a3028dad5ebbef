"""
Make rclpy and the ROS message packages unimportable in this process.

``make test`` runs the tests not marked ``ros`` with ``SEA_DIAGNOSTICS_NO_ROS=1``, which makes
``conftest.py`` call :func:`install`: those tests, and every layer below ``nodes/``, then prove
that they need no ROS.
"""
import importlib.abc
import sys

BLOCKED = ("rclpy", "rcl_interfaces", "builtin_interfaces", "sensor_msgs", "diagnostic_msgs",
           "std_msgs", "std_srvs", "rosidl_parser", "rosidl_runtime_py", "rpyutils",
           "ament_index_python")
ENV = "SEA_DIAGNOSTICS_NO_ROS"


class _Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"{name} is blocked: this run proves the code under test "
                                      f"needs no ROS ({ENV}=1)", name=name)
        return None


def install() -> None:
    """Block the ROS packages from here on; fails if one is imported already."""
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
    if loaded:
        raise RuntimeError(f"already imported: {', '.join(loaded)}")
    sys.meta_path.insert(0, _Blocker())
