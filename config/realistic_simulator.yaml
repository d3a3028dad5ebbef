# The realistic simulator profile: the paper's joint (paper_simulator.yaml, every value equal)
# with every nuisance a real robot adds turned on: a heating winding, gear backlash, torque
# ripple, a payload picked up mid-run, a torque sensor with hysteresis and zero drift, a
# drifting current-sense offset, and a driver's stamp jitter, lost messages and drifting clock.
# Each magnitude's source is given beside it and in docs/method.md ("Nuisance physics").
# Load with: ros2 run sea_diagnostics simulator --ros-args --params-file realistic_simulator.yaml
sea_simulator:
  ros__parameters:
    joints: [sea_joint]
    rate_hz: 1000.0               # a typical joint-controller rate
    internal_rate_hz: 5000.0      # current loop and nonlinear torques; the linear part is stepped exactly
    seed: 1                       # every noise stream derives from it
    timing:                       # (node only) what a driver on a non-real-time kernel does
      jitter_periods: 0.3         # +-0.3 ms at 1 kHz: cyclictest latencies without PREEMPT_RT
      loss_probability: 0.001     # one burst per second of a congested network
      loss_burst: 3               # cycles lost per burst
      drift_ppm: 20.0             # a second board's crystal (tens of ppm)
      drift_topic: motor_current  # that board stamps the current
    sea_joint:
      plant:
        gear_ratio: 105.0         # paper: G_r = 105
        k1: 5729.5779513          # paper: K1 = 100 N·m/deg
        k2: 65.6561270            # paper: K2 = 0.02 N·m/deg² = 0.02 x (180/pi)² = 65.656 N·m/rad²
        g1: 105.05                # paper: G1 = 105.05
        k_t: 0.07                 # open: a 200 W class brushless motor (N·m/A)
        k_e: 0.07                 # open: equal to K_T in SI units (V·s/rad)
        resistance: 0.35          # open: terminal resistance (Ω)
        inductance: 0.00025       # open: terminal inductance (H); L/R = 0.7 ms
        rotor_inertia: 1.5e-5     # open: rotor inertia (kg·m²), 0.165 kg·m² seen through 105:1
        gear_inertia: 0.01        # open: harmonic drive at its output (kg·m²)
        rotor_damping: 2.0e-5     # open: motor bearings and eddy losses (N·m·s/rad)
        gear_damping: 0.8         # open: gearbox viscous losses at its output (N·m·s/rad)
        coulomb_friction: 0.3     # open: gearbox dry friction (N·m), not in the monitor's model
        coulomb_velocity_rad_s: 0.01  # open: tanh smoothing of the friction sign
        load_inertia: 0.6         # open: a 1 m link with payload (kg·m²)
        gravity_torque: 40.0      # open: m g l; puts the nominal torsional residual at 2/3 of 12 N·m
        load_damping: 0.2         # open: output bearing (N·m·s/rad)
        voltage_limit: 48.0       # open: a 48 V bus
        current_limit: 15.0       # open: the drive's current limit (A)
        position_kp: 800.0        # open: 5 Hz position bandwidth with 0.78 kg·m² total inertia
        position_kd: 30.0         # open: damping of that loop (N·m·s/rad)
        current_bandwidth_hz: 500.0   # open: PI current loop, pole-zero cancelling L/R
        # Nuisances, all off in paper_simulator.yaml:
        thermal_resistance_k_per_w: 5.0   # winding to ambient: data sheets of 100-200 W brushless
                                          # motors give 1-2 K/W winding-housing + 3-5 housing-air
        thermal_time_constant_s: 300.0    # minutes: the motor's, not the winding's (tens of s)
        resistance_temp_coeff_per_k: 0.00393  # copper at 20 °C (IEC 60028)
        initial_temperature_rise_k: 0.0   # starts cold; ~25 K after 10 min of this motion
        backlash_rad: 2.9e-4              # 1 arcmin: a harmonic drive's lost motion (< 1 arcmin)
        ripple_torque: 0.5                # N·m at the output: 2 % of the motor's 0.28 N·m x 105
        ripple_cycles_per_rev: 24.0       # 6th electrical harmonic of a 4-pole-pair motor
        payload_start_s: 30.0             # a part picked up mid-run, unknown to the controller:
        payload_inertia: 0.32             # 0.5 kg at 0.8 m: 0.5 x 0.8² kg·m²
        payload_gravity_torque: 3.9       # and 0.5 x 9.81 x 0.8 N·m
      trajectory:
        start: 0.2                # rad; starts at rest, holding gravity
        center: 0.8               # rad
        amplitudes: [0.5, 0.1]    # rad; 0.2 .. 1.4 rad, so gravity torque spans 8 .. 39 N·m
        frequencies_hz: [0.25, 0.65]  # slow pick-and-place motion
        phases: [0.0, 0.0]
        ramp_s: 1.0               # blend from rest
      noise:                      # standard deviations of band-limited white noise
        theta_m: 2.0e-4           # rad, Hall/encoder interpolation jitter
        theta_l: 5.0e-5           # rad, a 16-bit magnetic output encoder
        tau_sea: 0.2              # N·m, spring deflection sensor
        i_m: 0.02                 # A, current sense amplifier
        v_m: 0.05                 # V, bus voltage times duty cycle
      quantum:                    # quantisation steps
        theta_m: 0.0015339808     # rad, 4096 counts per motor revolution
        theta_l: 9.5873799e-5     # rad, 65536 counts per revolution
        i_m: 0.005                # A, 12-bit ADC over +-10 A
        v_m: 0.01                 # V
      drift:                      # random-walk intensity of the zero offset (unit/sqrt(s))
        tau_sea: 1.7e-3           # N·m: 0.1 N·m after an hour, 0.1 % of a 100 N·m range
        i_m: 1.0e-4               # A: 6 mA after an hour, a current-sense amplifier warming up
      hysteresis:                 # half-width of the hysteresis band
        tau_sea: 0.1              # N·m: strain-gauge torque sensors, 0.05-0.2 % of full scale
      fault:
        sensor: none              # healthy; the scenarios set a fault here
        kind: bias
        start_s: 5.0
        magnitude: 0.0
