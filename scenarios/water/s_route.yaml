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
  # the legs swing at the commanded rates (under water the legs' caudal fins propel the robot,
  # and the pectoral fins' lift goes with the speed squared): a motor that never reads omega_in
  # and omega_out (the PID on a fixed 2.0 rad/s both ways, no pause) passed every other check
  # here, its strokes 95 % (in) and 137 % (out) fast. The PID lags after each reversal and
  # catches up: its strokes run 5.8 % (in) and 7.4 % (out) fast over their middle; ff_pd's are
  # within 0.1 %. constant_swing's bands: each stroke -3..+10 % of its setpoint.
  - {name: kick at omega_in (each stroke -3..+10 %), kind: swing, metric: inward_rate, setpoint: omega_in,
     signal: phi_l, window: [end-10, end], min: -0.03, max: 0.10}
  - {name: return at omega_out (each stroke -3..+10 %), kind: swing, metric: outward_rate, setpoint: omega_out,
     signal: phi_l, window: [end-10, end], min: -0.03, max: 0.10}
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper gives no rating for its RE 35 motors; the bound is about 1.5 times the larger of
  # the shipped leg loops' figures here: pid 0.80 A, ff_pd 1.94 A (under water the legs drive
  # the caudal fins). The PID with a +-20 V square wave alternating every 1 ms tick on top
  # passed every other check here, drawing 11.5 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
plots:
  - {title: path, kind: xy, signals: [x, y]}
  - {title: heading and rudder, signals: [psi, rudder]}
