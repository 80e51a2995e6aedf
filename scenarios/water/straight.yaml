# yaml-language-server: $schema=../scenario.schema.json
# Section VI: swimming straight with the legs' caudal fins at the nominal swing (the Fig. 13
# rates). The paper: "the robot can reach a stable speed of 0.4 m/s". Second generation in water:
# 13 kg (G_p 112.7 N with the legs' 2 x 7.35 N), displacing 13 kg. Released 10 cm above its
# 0.5 m target depth: neutral, it would stay there with the fins at 0, so the fin PID must dive
# it and then hold it (fins that do nothing fail the depth check).
name: water_straight
description: swimming straight at the nominal swing; steady speed against the paper's 0.4 m/s
duration: 30.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, z0: -0.4}
controllers:
  motor: {impl: pid}
  fins: {impl: pid}
setpoints: {omega_in: 1.17, omega_out: 0.975, depth_target: 0.5, roll_target: 0.0, pitch_target: 0.0}
log: [v, x, y, depth, imu_pitch, imu_roll, fin_l, fin_r, thrust]
checks:
  - {name: steady speed 0.4 +- 0.05 m/s, kind: mean, signal: v, window: [end-15, end], min: 0.35, max: 0.45}
  - {name: dives to 0.5 m and holds it within 3 cm from 10 s, kind: band, signal: depth, window: [10, end], min: 0.47, max: 0.53}
  - {name: no more than 7 cm past it on the way, kind: band, signal: depth, max: 0.57}
plots:
  - {title: speed, signals: [v]}
  - {title: depth and attitude, signals: [depth, imu_pitch, imu_roll]}
