# yaml-language-server: $schema=../scenario.schema.json
# Fig. 24 (c): swimming an S route with the front rudder: left for 10 s, right for 10 s, at 0.4 m
# depth. Released 10 cm above it (neutral: fins at 0 would leave it there), the fins dive it.
name: water_s_route
description: S route with the front rudder at 0.4 m depth
duration: 30.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, z0: -0.3}
controllers:
  motor: {impl: pid}
  fins: {impl: pid}
setpoints:
  omega_in: 1.17
  omega_out: 0.975
  depth_target: 0.4
  roll_target: 0.0
  pitch_target: 0.0
  rudder: [[0, 0.0], [5, 0.4], [15, -0.4], [25, 0.0]]
log: [v, x, y, psi, yaw_rate, rudder, depth]
checks:
  - {name: turns left with the rudder left, kind: mean, signal: yaw_rate, window: [7, 15], min: 0.05}
  - {name: turns right with the rudder right, kind: mean, signal: yaw_rate, window: [17, 25], max: -0.05}
  - {name: at 0.4 m within 3 cm while turning, kind: band, signal: depth, window: [8, end], min: 0.37, max: 0.43}
plots:
  - {title: path, kind: xy, signals: [x, y]}
  - {title: heading and rudder, signals: [psi, rudder]}
