# yaml-language-server: $schema=../scenario.schema.json
# The paper's Fig. 19: the fuzzy PID speed controller with a target of 0.5 m/s. "The robot
# reaches the target velocity within a swing period, and the actual velocity of the robot is
# able to track the target velocity."
# From rest the first kick gains most when it is slow (the wheels slide at beta_max, so the
# impulse grows with the kick's duration): the controller kicks at 1.17 rad/s, returns at the
# fastest tested rate (1.755 rad/s) without a pause while far below the target, and kicks
# again at the rate where the wheels reach the sliding limit (controllers/speed.py).
name: fuzzy_pid_target
description: Fig. 19, fuzzy PID speed control to 0.5 m/s from rest
duration: 20.0
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid}
setpoints:
  v_target: 0.5
log: [v, encoder_v, v_target, omega_in, omega_out, pause, brake, phi_l, phi_r, x]
log_interval: 0.005
checks:
  - name: reaches 0.475 m/s (5 % of the target) from rest within 1.0 s (paper - within a swing period)
    kind: reach
    signal: v
    level: 0.475
    max: 1.0
  - name: period-mean speed settles within 5 % of its final value
    kind: settling
    signal: v
    average: 0.82       # one swing period at the steady omega_in ~1.45 rad/s
    tolerance: 0.05
    max: 8.0
  - name: tracks the target, mean speed 0.500 +- 0.01 m/s
    kind: mean
    signal: v
    window: [8, end]
    min: 0.49
    max: 0.51
  - name: tracks the target, speed within 0.40-0.60 m/s (the stroke's own ripple)
    kind: band
    signal: v
    window: [8, end]
    min: 0.40
    max: 0.60
  # on level ground the gait holds the speed (the paper's speed loop commands the swing rates);
  # the brake is for descents (slope_descent). The fuzzy PID never brakes on the way up to 0.5
  # m/s (mean 0). A speed loop that swings the legs flat out (2.0 rad/s both ways, no pause) and
  # holds the speed with the brake alone passed every other check here, and so did a motor that
  # never reads the commanded rates (2.0 rad/s, no pause): both brake 0.12 on average, 93 % of
  # the time.
  - {name: brake barely used (mean at most 0.02) - the gait holds the speed, kind: mean, signal: brake, max: 0.02}
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper names its motors (RE 35) but gives no rating; the bound is about 1.5 times the
  # larger of the shipped leg loops' figures here: pid 0.84 A, ff_pd 2.06 A (reversals as fast
  # as the supply allows, its current peaks at each one). The PID with a +-20 V square wave
  # alternating every 1 ms tick on top passed every other check here, drawing 11.5 A. The legs
  # swung flat out (the brake check above) draw 2.4 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
plots:
  - title: speed
    signals: [v, v_target]
  - title: gait commanded
    signals: [omega_in, omega_out, pause]
