# yaml-language-server: $schema=../scenario.schema.json
# Backward locomotion (Section V-B): with the anti-bias wheels mounted reversed the directions
# of beta and the friction are opposite, and the robot moves backward, controllably: the fuzzy
# PID (direction -1) holds backward speeds of 0.3 and then 0.45 m/s.
name: backward
description: reversed wheels, fuzzy PID speed control backward at 0.3 then 0.45 m/s
duration: 30.0
plant:
  wheel_direction: -1
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid, params: {direction: -1}}
setpoints:
  v_target: [[0, -0.3], [15, -0.45]]
log: [v, x, v_target, omega_in, brake]
log_interval: 0.005
checks:
  - {name: holds -0.3 m/s, kind: mean, signal: v, window: [8, 15], min: -0.32, max: -0.28}
  - {name: holds -0.45 m/s, kind: mean, signal: v, window: [23, 30], min: -0.47, max: -0.43}
  - {name: moves backward all along, kind: band, signal: v, window: [1, end], min: -0.6, max: 0.0}
  - {name: ends well behind the start, kind: final, signal: x, max: -8.0}
  # on level ground the gait holds the speed (the paper's speed loop commands the swing rates);
  # the brake is for descents (slope_descent). The fuzzy PID brakes only to catch the start-up
  # overshoot (1.2-1.7 s): mean 0.0022 over the run (1.6 % of the time). A speed loop that
  # swings the legs flat out (2.0 rad/s both ways, no pause) and holds the speed with the brake
  # alone passed every other check here, and so did a motor that never reads the commanded rates
  # (2.0 rad/s, no pause): both brake 0.148 on average, 94 % of the time.
  - {name: brake barely used (mean at most 0.02) - the gait holds the speed, kind: mean, signal: brake, max: 0.02}
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper names its motors (RE 35) but gives no rating; the bound is about 1.5 times the
  # larger of the shipped leg loops' figures here: pid 0.64 A, ff_pd 1.69 A (reversals as fast
  # as the supply allows, its current peaks at each one). The PID with a +-20 V square wave
  # alternating every 1 ms tick on top passed every other check here, drawing 11.5 A. The legs
  # swung flat out (the brake check above) draw 2.4 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
plots:
  - title: speed
    signals: [v, v_target]
