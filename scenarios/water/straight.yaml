# yaml-language-server: $schema=../scenario.schema.json
# Section VI: swimming straight with the legs' caudal fins at the nominal swing (the Fig. 13
# rates). The paper: "the robot can reach a stable speed of 0.4 m/s". Second generation in water:
# 13 kg (G_p 112.7 N with the legs' 2 x 7.35 N), displacing 13 kg; the fin PID holds 0.5 m depth.
name: water_straight
description: swimming straight at the nominal swing; steady speed against the paper's 0.4 m/s
duration: 30.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, z0: -0.5}
controllers:
  motor: {impl: pid}
  fins: {impl: pid}
setpoints: {omega_in: 1.17, omega_out: 0.975, depth_target: 0.5, roll_target: 0.0, pitch_target: 0.0}
log: [v, x, y, depth, imu_pitch, imu_roll, fin_l, fin_r, thrust]
checks:
  - {name: steady speed 0.4 +- 0.05 m/s, kind: mean, signal: v, window: [end-15, end], min: 0.35, max: 0.45}
  - {name: depth held within 5 cm, kind: band, signal: depth, window: [5, end], min: 0.45, max: 0.55}
plots:
  - {title: speed, signals: [v]}
  - {title: depth and attitude, signals: [depth, imu_pitch, imu_roll]}
