"""
Shared fixtures: the paper's configuration as shipped in config/.

DDS traffic of the tests stays on this machine (loopback discovery) and in a domain of its own,
so that two test runs, or a test run and the main job, do not hear each other.

Tests that need rclpy are marked ``ros``. With ``SEA_DIAGNOSTICS_NO_ROS=1`` (the first half of
``make test``) the ROS packages cannot be imported at all (``noros.py``).
"""
import os
from pathlib import Path

import pytest

import noros

if os.environ.get(noros.ENV) == "1":
    noros.install()

from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.analysis.scenarios import load_scenarios
from sea_diagnostics.sim.simulation import SimulationConfig

CONFIG = Path(__file__).resolve().parent.parent / "config"

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))


@pytest.fixture(scope="session")
def monitor_params():
    """Return the ros__parameters of config/paper_monitor.yaml, as a plain dict."""
    return load_node_parameters(CONFIG / "paper_monitor.yaml", "sea_monitor")


@pytest.fixture(scope="session")
def simulator_params():
    """Return the ros__parameters of config/paper_simulator.yaml, as a plain dict."""
    return load_node_parameters(CONFIG / "paper_simulator.yaml", "sea_simulator")


@pytest.fixture(scope="session")
def monitor_config(monitor_params):
    return MonitorConfig.from_mapping(monitor_params)


@pytest.fixture(scope="session")
def simulator_config(simulator_params):
    return SimulationConfig.from_mapping(simulator_params)


@pytest.fixture(scope="session")
def scenarios():
    """(duration_s, {name: Scenario}) of config/paper_scenarios.yaml."""
    duration, items = load_scenarios(CONFIG / "paper_scenarios.yaml")
    return duration, {s.name: s for s in items}
