# yaml-language-server: $schema=../scenario.schema.json
# "The maximal velocity can reach 1 m/s on land" (Section V-D). The paper's ranges end at
# omega_in 2.34 and omega_out 1.755 rad/s; at those rates the FMU reaches 0.90 m/s (no pause).
# The motors allow more (5.2 rad/s without load): omega_in 3.0 rad/s with omega_out 1.755 and
# no pause gives about 1 m/s.
name: top_speed
description: the highest swing rates; top speed against the paper's 1 m/s
duration: 20.0
controllers:
  motor: {impl: pid, params: {pause: 0.0}}
setpoints:
  omega_in: 3.0
  omega_out: 1.755
log: [v, x, phi_l, u_motor_l, i_l]
checks:
  - {name: top speed about 1 m/s (0.9-1.1), kind: mean, signal: v, window: [end-8, end], min: 0.9, max: 1.1}
  # (no check of the motor's supply: a command outside +-30 V is a `rejected` fault that ends the
  # run, and the FMU refuses one, so such a check could not fail)
  # the speed of the commanded swing, not of any swing: a bang-bang at 16 V or a square wave in
  # time reach 1 m/s too, with strokes 54 and 93 % faster than omega_out (the square wave's legs
  # out to 1.08 rad). The PID's strokes run up to 12 % (in) and 15 % (out) fast at these rates.
  # The setpoints are constant, so a gait tuned to them still passes (a bang-bang at -18 V in,
  # +10 V out, reversing at the swing limits: strokes +2 and -4 %). No file of one constant
  # setpoint can tell such a gait from a rate loop; in omega_in_sweep and omega_out_sweep every
  # point is another rate, and a gait would have to be tuned again for each.
  - {name: kick at omega_in (each stroke -5..+15 %), kind: swing, metric: inward_rate, setpoint: omega_in,
     signal: phi_l, window: [end-8, end], min: -0.05, max: 0.15}
  - {name: return at omega_out (each stroke -5..+20 %), kind: swing, metric: outward_rate, setpoint: omega_out,
     signal: phi_l, window: [end-8, end], min: -0.05, max: 0.20}
  - {name: swing range within 3pi/20..11pi/40 +- 0.03 rad, kind: band, signal: phi_l, window: [end-8, end],
     min: 0.441, max: 0.894}
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper names its motors (RE 35) but gives no rating; the bound is about 1.5 times the
  # larger of the shipped leg loops' figures here: pid 2.97 A, ff_pd 4.92 A (reversals as fast
  # as the supply allows, its current peaks at each one). The PID with a +-20 V square wave
  # alternating every 1 ms tick on top passed every other check here, drawing 9.9 A. (At these
  # rates the PID's own current is 4 times Fig. 13's.)
  - {name: left motor's RMS current at most 7.0 A, kind: rms, signal: i_l, max: 7.0}
  - {name: right motor's RMS current at most 7.0 A, kind: rms, signal: i_r, max: 7.0}
plots:
  - {title: speed, signals: [v]}
