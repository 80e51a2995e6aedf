# yaml-language-server: $schema=../scenario.schema.json
# The paper's Fig. 19: the fuzzy PID speed controller with a target of 0.5 m/s. "The robot
# reaches the target velocity within a swing period, and the actual velocity of the robot is
# able to track the target velocity."
name: fuzzy_pid_target
description: Fig. 19, fuzzy PID speed control to 0.5 m/s from rest
duration: 20.0
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid}
setpoints:
  v_target: 0.5
log: [v, encoder_v, v_target, omega_in, omega_out, brake, phi_l, phi_r, x]
log_interval: 0.005
checks:
  - name: reaches 0.5 m/s from rest (paper - within a swing period)
    # Not reproducible with the paper's own equations: the wheels slide at beta_max, so one
    # kick (pi/8 at omega_in) adds at most ~0.12 m/s and the inward swing is a third of a
    # period. We check the time it takes from rest.
    kind: reach
    signal: v
    level: 0.5
    max: 4.0
  - name: period-mean speed settles within 5 % of its final value
    kind: settling
    signal: v
    average: 0.82       # one swing period at the steady omega_in ~1.45 rad/s
    tolerance: 0.05
    max: 8.0
  - name: tracks the target, mean speed 0.5 +- 0.02 m/s
    kind: mean
    signal: v
    window: [8, end]
    min: 0.48
    max: 0.52
  - name: tracks the target, speed within 0.40-0.60 m/s (the stroke's own ripple)
    kind: band
    signal: v
    window: [8, end]
    min: 0.40
    max: 0.60
plots:
  - title: speed
    signals: [v, v_target]
  - title: swing rate
    signals: [omega_in]
