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
  - {title: depth, signals: [depth, depth_target]}
  - {title: pitch and fins, signals: [imu_pitch, fin_l]}
