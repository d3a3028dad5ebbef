# Column layout of the Kinova Gen3 logs in ../shared/data/kinova_gen3/ (CC0 1.0; from the public
# repository wissem01chiha/dynamic-identification, datasets/kinova/). One row per millisecond for
# all seven joints; this layout reads joint 4, the joint that moves in joint_4_trapez.csv.
# Use: sea-diagnostics calibrate joint_4_trapez.csv --layout kinova_gen3_layout.yaml \
#          --params kinova_gen3_monitor.yaml --out joint_4.yaml
# Caution (docs/calibration.md, Real data): the Torque<j> columns are not sensor readings; they
# are the controller's model torque of the commanded motion.
time: {column: Time, scale: 0.001}   # a sample counter at 1 kHz: stamps in s
joints:
  joint_4:
    theta_l: {column: Position4}     # output angle [rad]: a rigid joint's gearbox output
    tau_sea: {column: Torque4}       # joint torque [N·m]; rises with the current (K_i > 0)
    i_m: {column: Cur4}              # motor current [A]
