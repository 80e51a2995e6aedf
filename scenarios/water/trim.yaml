# yaml-language-server: $schema=../scenario.schema.json
# Holding depth against a trim error. The paper's robot "displaces water of 13 kg approximately":
# no robot is trimmed exactly neutral, and one that is (water/straight) holds its depth with the
# fins at 0. This one is 0.2 kg light (2 N of buoyancy too much), released at the target depth:
# the fins must press it down at once and go on doing so. Fins at 0 let it float to the surface.
# (At 0.5 kg, 4.9 N, neither fin controller holds it: both fins at the stall angle lift 5.0 N at
# 0.4 m/s, 2 x 1/2 rho u^2 A C_L(0.35 rad), no margin left; docs/fidelity.md.)
name: water_trim
description: hold 0.5 m depth with the robot 2 N light, at the nominal swing
duration: 30.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.2, z0: -0.5}
controllers:
  motor: {impl: pid}
  fins: {impl: pid}
setpoints: {omega_in: 1.17, omega_out: 0.975, depth_target: 0.5, roll_target: 0.0, pitch_target: 0.0}
log: [v, depth, imu_pitch, fin_l, fin_r, depth_target]
checks:
  - {name: never more than 8 cm off the depth (the release), kind: band, signal: depth, min: 0.42, max: 0.58}
  - {name: depth held within 3 cm from 5 s, kind: band, signal: depth, window: [5, end], min: 0.47, max: 0.53}
  - {name: swims on at 0.4 +- 0.05 m/s (pitched a little), kind: mean, signal: v, window: [end-15, end], min: 0.35, max: 0.45}
plots:
  - {title: depth, signals: [depth, depth_target]}
  - {title: pitch and fins, signals: [imu_pitch, fin_l]}
