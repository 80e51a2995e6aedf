# yaml-language-server: $schema=../scenario.schema.json
# Fig. 24 (b): descending. From just under the surface to 0.8 m (the pool is 1.0 m deep) with
# the pectoral fins pressing down, then held.
name: water_descend
description: descend from 0.2 m to 0.8 m depth and hold it
duration: 30.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, z0: -0.2}
controllers:
  motor: {impl: pid}
  fins: {impl: pid}
setpoints: {omega_in: 1.17, omega_out: 0.975, depth_target: 0.8, roll_target: 0.0, pitch_target: 0.0}
log: [v, depth, imu_pitch, fin_l, fin_r, depth_target]
checks:
  - {name: reaches 0.75 m, kind: reach, signal: depth, level: 0.75, max: 15.0}
  - {name: holds 0.8 m within 5 cm, kind: band, signal: depth, window: [18, end], min: 0.75, max: 0.85}
plots:
  - {title: depth, signals: [depth, depth_target]}
  - {title: pitch and fins, signals: [imu_pitch, fin_l]}
