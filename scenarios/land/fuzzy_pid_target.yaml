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
plots:
  - title: speed
    signals: [v, v_target]
  - title: gait commanded
    signals: [omega_in, omega_out, pause]
