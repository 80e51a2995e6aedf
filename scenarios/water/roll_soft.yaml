# yaml-language-server: $schema=../scenario.schema.json
# water/roll.yaml on a robot of half the restoring moment (metacentric height 1 cm, not 2:
# its ballast higher). Fins set from the targets alone, reading neither the IMU nor the
# depth, give the same fin angles on both robots, so their settled angle here comes out about
# twice as large (2.0x for roll, 1.6-1.9x for pitch, measured): no such fins stay within
# 0.17-0.23 rad, a ratio of 1.35, on both. A search over the gain from 0.3 to 2.5 rad/rad
# found none that passes both files (docs/fidelity.md); the fin PID and LQR pass both.
name: water_roll_soft
description: commanded roll 0.2 rad and back, by opposite pectoral fin angles (a robot of half the restoring moment)
duration: 30.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, metacentric_height: 0.01, z0: -0.5}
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
