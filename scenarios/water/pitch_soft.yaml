# yaml-language-server: $schema=../scenario.schema.json
# water/pitch.yaml on a robot of half the restoring moment (metacentric height 1 cm, not 2:
# its ballast higher). Fins set from the targets alone, reading neither the IMU nor the
# depth, give the same fin angles on both robots, so their settled angle here comes out about
# twice as large (2.0x for roll, 1.6-1.9x for pitch, measured): no such fins stay within
# 0.12-0.18 rad, a ratio of 1.5, on both. A search over the gain from 0.3 to 2.5 rad/rad
# found none that passes both files (docs/fidelity.md); the fin PID and LQR pass both.
name: water_pitch_soft
description: commanded pitch 0.15 rad and back, by equal pectoral fin angles (a robot of half the restoring moment)
duration: 25.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, metacentric_height: 0.01, z0: -0.8}
controllers:
  motor: {impl: pid}
  fins: {impl: pid, params: {depth_control: false}}
setpoints:
  omega_in: 1.17
  omega_out: 0.975
  depth_target: 0.0
  roll_target: 0.0
  pitch_target: [[0, 0.0], [4, 0.15], [14, 0.0]]
log: [v, depth, imu_pitch, pitch_target, fin_l, fin_r]
checks:
  - {name: pitch 0.15 rad tracked (mean within 0.03), kind: mean, signal: imu_pitch, window: [9, 14], min: 0.12, max: 0.18}
  - {name: back to level, kind: mean, signal: imu_pitch, window: [20, 25], min: -0.03, max: 0.03}
plots:
  - {title: pitch, signals: [imu_pitch, pitch_target]}
  - {title: depth, signals: [depth]}
