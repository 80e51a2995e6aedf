# yaml-language-server: $schema=../scenario.schema.json
# Fig. 8 (c) of the paper: opposite pectoral fin angles roll the robot. Commanded roll 0.2 rad,
# then back to level, while swimming at the nominal swing.
name: water_roll
description: commanded roll 0.2 rad and back, by opposite pectoral fin angles
duration: 30.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, z0: -0.5}
controllers:
  motor: {impl: pid}
  fins: {impl: pid}
setpoints:
  omega_in: 1.17
  omega_out: 0.975
  depth_target: 0.5
  pitch_target: 0.0
  roll_target: [[0, 0.0], [5, 0.2], [20, 0.0]]
log: [v, depth, imu_roll, roll_target, fin_l, fin_r]
checks:
  - {name: roll 0.2 rad tracked (mean within 0.03), kind: mean, signal: imu_roll, window: [12, 20], min: 0.17, max: 0.23}
  - {name: back to level, kind: mean, signal: imu_roll, window: [26, 30], min: -0.03, max: 0.03}
plots:
  - {title: roll, signals: [imu_roll, roll_target]}
  - {title: fins, signals: [fin_l, fin_r]}
