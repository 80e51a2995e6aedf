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
  # the shipped leg loops' figures here: pid 0.81 A, ff_pd 1.94 A (under water the legs drive
  # the caudal fins). The PID with a +-20 V square wave alternating every 1 ms tick on top
  # passed every other check here, drawing 11.5 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
plots:
  - {title: pitch, signals: [imu_pitch, pitch_target]}
  - {title: depth, signals: [depth]}
