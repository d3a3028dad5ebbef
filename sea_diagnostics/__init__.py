"""
Model-based sensor diagnostics for joints driven by series elastic actuators.

The public API: load a configuration, run the monitor's pipeline over samples or recordings,
calibrate it from healthy recordings, and simulate a faultable joint.

Examples
--------
>>> import sea_diagnostics as sd
>>> config = sd.load_monitor_config(sd.config_dir() / "paper_monitor.yaml")
>>> sim = sd.load_simulation_config(sd.config_dir() / "paper_simulator.yaml")
>>> samples = sd.Simulation(sim).run(1.0)["sea_joint"]
>>> monitor = sd.JointMonitor(config.joints[0], config.settings)
>>> out = monitor.process(samples.t, samples.measured)
>>> sorted(out), bool(out["torsional_spring"].fault.any())
(['electrical_motor', 'joint_dynamics', 'torsional_spring'], False)

The layers (``docs/design.md``): :mod:`.core` (numpy and scipy only), :mod:`.online`,
:mod:`.sim`, :mod:`.io`, :mod:`.analysis`, :mod:`.app`, and :mod:`.nodes`, the only one that
imports rclpy. Names here load their module on first use, so importing the package costs
nothing beyond what is used.

"""
import importlib

__version__ = "0.1.0"

_EXPORTS = {
    # configuration
    "config_dir": "io.package_files",
    "load_monitor_config": "io.param_files",
    "load_simulation_config": "io.param_files",
    "CONSTRAINTS": "core.params",
    "JointParams": "core.params",
    "MonitorConfig": "core.params",
    "MonitorSettings": "core.params",
    "ParameterError": "core.validation",
    # the pipeline
    "ChannelOutput": "core.monitor",
    "JointMonitor": "core.monitor",
    "Level": "core.detector",
    # recordings
    "JointRecord": "io.recording",
    "Recording": "io.recording",
    "RecordingError": "io.recording",
    "read_recording": "io.formats",
    "write_recording": "io.formats",
    # offline tools
    "ConstraintReport": "analysis.analyze",
    "analyze": "analysis.analyze",
    "CalibrationOptions": "analysis.calibrate",
    "JointCalibration": "analysis.calibrate",
    "calibrate": "analysis.calibrate",
    "calibrated_parameters": "analysis.calibrate",
    "IdentificationError": "analysis.identify",
    "Scenario": "analysis.scenarios",
    "load_scenarios": "analysis.scenarios",
    "run_scenario": "analysis.scenarios",
    # the simulated joint
    "FaultSpec": "sim.faults",
    "PlantParams": "sim.plant",
    "Trajectory": "sim.plant",
    "BatchSimulation": "sim.simulation",
    "JointSimConfig": "sim.simulation",
    "SimChunk": "sim.simulation",
    "Simulation": "sim.simulation",
    "SimulationConfig": "sim.simulation",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # the next access is a plain lookup
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
