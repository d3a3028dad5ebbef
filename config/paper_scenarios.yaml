# The scenarios of the main job: the paper's two tau_sea faults and one fault per other sensor.
# Each fault is applied to joint sea_joint of paper_simulator.yaml; `expect` lists the constraints
# that contain the faulty sensor and so must raise it (r1: theta_m, theta_l, tau_sea;
# r2: theta_l, tau_sea, i_m; r3: dtheta_m, i_m, v_m).
duration_s: 10.0
scenarios:
  - name: nominal
    fault: {sensor: none}
    expect: []
    reason: paper Fig. 3, no fault
  - name: tau_sea_bias
    fault: {sensor: tau_sea, kind: bias, start_s: 5.0, magnitude: 15.0}
    expect: [torsional_spring, joint_dynamics]
    reason: paper Fig. 4, T0 = 5 s; 15 N·m is above the 12 N·m threshold at every load
  - name: tau_sea_stuck
    fault: {sensor: tau_sea, kind: stuck, start_s: 3.1}
    expect: [torsional_spring, joint_dynamics]
    reason: paper Fig. 5, T0 = 3.1 s
  - name: theta_m_stuck
    fault: {sensor: theta_m, kind: stuck, start_s: 4.0}
    expect: [torsional_spring, electrical_motor]
    reason: a Hall sensor that stops counting while the joint moves
  - name: theta_l_stuck
    fault: {sensor: theta_l, kind: stuck, start_s: 4.0}
    expect: [torsional_spring, joint_dynamics]
    reason: an output encoder that freezes while the joint moves
  - name: i_m_bias
    fault: {sensor: i_m, kind: bias, start_s: 4.0, magnitude: 1.0}
    expect: [joint_dynamics, electrical_motor]
    reason: a current-sense offset of 1 A (7.4 N·m at the output, 0.35 V across R)
  - name: v_m_bias
    fault: {sensor: v_m, kind: bias, start_s: 4.0, magnitude: 0.5}
    expect: [electrical_motor]
    reason: a voltage-measurement offset of 0.5 V
