# yaml-language-server: $schema=../scenario.schema.json
# Fig. 8 (a), (b): equal pectoral fin angles pitch the robot. Commanded pitch 0.15 rad nose up,
# then level; depth is left free (it climbs while pitched up).
name: water_pitch
description: commanded pitch 0.15 rad and back, by equal pectoral fin angles
duration: 25.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, z0: -0.8}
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
