"""
Reading ROS 2 parameter files (``--ros-args --params-file``) without rclpy.

A parameter file maps node names (``sea_monitor``, ``/sea_monitor`` or the wildcard ``/**``) to
``{ros__parameters: {...}}``. :func:`load_node_parameters` returns the ``ros__parameters`` of one
node, merged parameter by parameter with the wildcard section first, as rcl does.
:func:`load_monitor_config` and :func:`load_simulation_config` read and validate the files of
the two nodes.
"""
from __future__ import annotations

from pathlib import Path

import yaml

from ..core.params import MonitorConfig
from ..core.validation import ParameterError, flatten
from ..sim.simulation import SimulationConfig

__all__ = ["MONITOR_NODE", "SIMULATOR_NODE", "dump_node_parameters", "load_monitor_config",
           "load_node_parameters", "load_simulation_config", "nest"]

MONITOR_NODE = "sea_monitor"
"""Name of the monitor node, the section its parameter files give it."""
SIMULATOR_NODE = "sea_simulator"
"""Name of the simulator node."""


def load_node_parameters(path, node_name: str) -> dict:
    """
    Return the ``ros__parameters`` that the file gives node ``node_name``, with dotted keys.

    Parameters
    ----------
    path : str or Path
        The YAML parameter file.
    node_name : str
        Node name without namespace (``sea_monitor``).

    Raises
    ------
    ParameterError
        When the file cannot be read or parsed, or has no section for the node.

    """
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read parameter file: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(document, dict):
        raise ParameterError(f"{path}: expected a mapping of node names to ros__parameters")
    merged = {}
    found = False
    for key in ("/**", node_name, f"/{node_name}"):
        section = document.get(key)
        if section is None:
            continue
        found = True
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ParameterError(f"{path}: section {key!r} has no ros__parameters mapping")
        merged.update(flatten(section["ros__parameters"]))
    if not found:
        raise ParameterError(f"{path}: no section for node {node_name!r} "
                             f"(have: {', '.join(map(str, document))})")
    return merged


def nest(flat: dict) -> dict:
    """Dotted keys back into nested mappings, keeping the order of ``flat``."""
    out = {}
    for key, value in flat.items():
        node = out
        *heads, last = key.split(".")
        for h in heads:
            node = node.setdefault(h, {})
        node[last] = value
    return out


def dump_node_parameters(node_name: str, flat: dict, header: str = "") -> str:
    """
    Return a parameter file giving node ``node_name`` the parameters ``flat`` (dotted keys).

    ``header`` lines are written as YAML comments above it.
    """
    body = yaml.safe_dump({node_name: {"ros__parameters": nest(flat)}}, sort_keys=False,
                          default_flow_style=None, allow_unicode=True, width=100)
    comments = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comments + body


def load_monitor_config(path, node_name: str = MONITOR_NODE) -> MonitorConfig:
    """
    Load and validate the monitor configuration of a parameter file.

    Raises
    ------
    ParameterError
        For a file that cannot be read, or any bad value in it.

    Examples
    --------
    >>> from sea_diagnostics.io.package_files import config_file
    >>> config = load_monitor_config(config_file("paper_monitor.yaml"))
    >>> [j.name for j in config.joints], config.settings.sample_rate_hz
    (['sea_joint'], 1000.0)

    """
    return MonitorConfig.from_mapping(load_node_parameters(path, node_name))


def load_simulation_config(path, node_name: str = SIMULATOR_NODE) -> SimulationConfig:
    """
    Load and validate the simulator configuration of a parameter file.

    Raises
    ------
    ParameterError
        For a file that cannot be read, or any bad value in it.

    """
    return SimulationConfig.from_mapping(load_node_parameters(path, node_name))
