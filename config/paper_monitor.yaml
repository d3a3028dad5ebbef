# Monitor parameters for the paper's scenario (docs/method.md), in SI units and radians.
# Load with: ros2 run sea_diagnostics monitor --ros-args --params-file paper_monitor.yaml
sea_monitor:
  ros__parameters:
    joints: [sea_joint]
    sample_rate_hz: 1000.0        # the simulator's rate; the filters are discretised at it
    filter:
      cutoff_hz: 5.0              # paper: 2nd-order low-pass at 5 Hz
      mode: abs_then_filter       # paper: phi{|r|}, eqs. (12)-(14)
    differentiator:
      cutoff_hz: 100.0            # open: well above the 5 Hz residual filter, below the noise of d/dt at 1 kHz
    warn_fraction: 0.8            # WARN when the filtered residual passes 80 % of its threshold
    latch_faults: true            # a sensor fault stays raised until ~/reset_faults
    min_violation_s: 0.0          # the paper raises on the first sample over threshold
    stale_timeout_s: 0.5          # 500 missed samples at 1 kHz
    stale_is_fault: true          # fail-safe: no data is treated as a fault
    sync_tolerance_s: 0.00005     # 5 % of a period at 1 kHz: below the 10 % that +-45 % jitter leaves between cycles
    diagnostic_period_s: 0.5      # 2 Hz, as diagnostic_updater publishes by default
    qos_depth: 100                # 0.1 s of samples per topic at 1 kHz
    sea_joint:
      gear_ratio: 105.0           # paper: G_r = 105
      k_eq: 4583.6623610          # paper: K_eq = 80 N·m/deg; deliberately 20 % below the plant's K1
      k_sea: 5729.5779513         # open: the spring's nominal 100 N·m/deg, the plant's K1
      inertia: 0.175375           # open: rotor 1.5e-5 kg·m² x 105² + gearbox 0.01 kg·m², the plant's J
      damping: 1.0205             # open: rotor 2e-5 N·m·s/rad x 105² + gearbox 0.8 N·m·s/rad, the plant's B
      k_t: 0.07                   # open: torque constant of a 200 W class brushless motor
      resistance: 0.35            # open: terminal resistance of that motor
      inductance: 0.00025         # open: its terminal inductance, eq. (10); 0 would give eq. (11)
      k_e: 0.07                   # open: back-EMF constant, equal to K_T in SI for a brushless motor
      constraints: [torsional_spring, joint_dynamics, electrical_motor]
      velocity_source: differentiate   # the paper has no velocity sensor: d/dt of theta_m
      threshold:
        torsional_spring: 12.0    # paper: epsilon_Torsional = 12 N·m
        joint_dynamics: 3.0       # open: 2.4x the nominal peak of 1.2 N·m (unmodelled Coulomb friction, noise)
        electrical_motor: 0.2     # open: 6x the nominal peak of 0.034 V; a 0.6 A current or 0.2 V voltage error
