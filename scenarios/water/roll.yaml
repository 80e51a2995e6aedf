# yaml-language-server: $schema=../scenario.schema.json
# Fig. 8 (c) of the paper: opposite pectoral fin angles roll the robot. Commanded roll 0.2 rad,
# then back to level, while swimming at the nominal swing.
name: water_roll
description: commanded roll 0.2 rad and back, by opposite pectoral fin angles
duration: 30.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, z0: -0.5}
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
  - {title: roll, signals: [imu_roll, roll_target]}
  - {title: fins, signals: [fin_l, fin_r]}
