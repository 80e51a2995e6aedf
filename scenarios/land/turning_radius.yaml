# yaml-language-server: $schema=../scenario.schema.json
# "The turning radius is about 0.5 m" (Section V-D): full rudder (0.75 rad) at a steady swing.
# The radius is the least-squares circle through the path once the turn is steady.
name: turning_radius
description: full rudder at a steady swing; turning radius against the paper's 0.5 m
duration: 20.0
controllers:
  motor: {impl: pid}
setpoints:
  omega_in: 1.17
  omega_out: 0.975
  rudder: 0.75
log: [v, x, y, psi, yaw_rate, rudder]
checks:
  - {name: turning radius about 0.5 m (+-10 %), kind: turn_radius, signal: x, window: [5, end], min: 0.45, max: 0.55}
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper names its motors (RE 35) but gives no rating; the bound is about 1.5 times the
  # larger of the shipped leg loops' figures here: pid 0.75 A, ff_pd 1.94 A (reversals as fast
  # as the supply allows, its current peaks at each one). The PID with a +-20 V square wave
  # alternating every 1 ms tick on top passed every other check here, drawing 11.5 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
  # the legs swing at the commanded rates (the radius is the rudder's at this swing): a motor
  # that never reads omega_in and omega_out (the PID on a fixed 2.0 rad/s both ways, no pause)
  # passed every other check here, its strokes 95 % (in) and 134 % (out) fast. The PID lags
  # after each reversal and catches up: its strokes run 5.4 % (in) and 7.1 % (out) fast over
  # their middle; ff_pd's are within 0.1 %. constant_swing's bands: each stroke -3..+10 % of its
  # setpoint.
  - {name: kick at omega_in (each stroke -3..+10 %), kind: swing, metric: inward_rate, setpoint: omega_in,
     signal: phi_l, window: [end-10, end], min: -0.03, max: 0.10}
  - {name: return at omega_out (each stroke -3..+10 %), kind: swing, metric: outward_rate, setpoint: omega_out,
     signal: phi_l, window: [end-10, end], min: -0.03, max: 0.10}
plots:
  - {title: path, kind: xy, signals: [x, y]}
