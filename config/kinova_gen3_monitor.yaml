# Monitor parameters for joint 4 of a Kinova Gen3 arm: a rigid harmonic-drive joint with an output
# torque channel, no series spring, no motor encoder, no motor voltage (docs/calibration.md,
# Rigid joints). Only the joint-dynamics constraint applies. The values are starting points for
# `sea-diagnostics calibrate`, not a calibration.
sea_monitor:
  ros__parameters:
    joints: [joint_4]
    sample_rate_hz: 1000.0        # the logs' rate
    dynamics:
      cutoff_hz: 10.0             # every term of the rigid relation through a 10 Hz low-pass
    joint_4:
      transmission: rigid         # no spring: k_sea infinite, theta_l is the gearbox output
      constraints: [joint_dynamics]
      gear_ratio: 100.0           # Gen3 large actuator's harmonic drive (only K_T G_r matters)
      k_t: 0.0913                 # the drive's K_T G_r = 9.13 N·m/A (TorqueCur4 / Cur4) over G_r
      inertia: 0.5                # a guess for calibrate to replace [kg·m²]
      damping: 1.0                # a guess [N·m·s/rad]
      coulomb_friction: 1.5       # a guess [N·m]; calibrate identifies it
      coulomb_velocity_rad_s: 0.01
      threshold:
        joint_dynamics: 3.0       # a guess; calibrate sets it from held-out data
