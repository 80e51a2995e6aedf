# yaml-language-server: $schema=../scenario.schema.json
# The paper's Fig. 20: step changes of the target speed, each held to see the step response
# and the steady state. Rise, overshoot and settling per step by python-control's step_info
# on the speed averaged over one swing period (the stroke's own ripple is not overshoot).
# The gains are tuned for the ITAE of this scenario (controllers/speed_design.py). The loop
# acts once a stroke, so where a step falls in a stroke moves its response (pid_vs_fuzzy).
name: speed_steps
description: Fig. 20, fuzzy PID response to step changes of the target speed
duration: 48.0
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid}
setpoints:
  v_target: [[0, 0.3], [12, 0.5], [24, 0.4], [36, 0.6]]
log: [v, v_target, omega_in, brake, x]
log_interval: 0.005
checks:
  - name: every step after the first settles within 6 s (20 % of the step, period-averaged)
    kind: steps
    signal: v
    setpoint: v_target
    window: [11.9, end]
    average: 0.95
    tolerance: 0.20
    metric: settling_time
    max: 6.0
  - name: no step overshoots by more than 40 %
    kind: steps
    signal: v
    setpoint: v_target
    window: [11.9, end]
    average: 0.95
    tolerance: 0.20
    metric: overshoot
    max: 40.0
  - {name: holds 0.3 m/s, kind: mean, signal: v, window: [6, 12], min: 0.28, max: 0.32}
  - {name: holds 0.5 m/s, kind: mean, signal: v, window: [18, 24], min: 0.48, max: 0.52}
  - {name: holds 0.4 m/s, kind: mean, signal: v, window: [30, 36], min: 0.38, max: 0.42}
  - {name: holds 0.6 m/s, kind: mean, signal: v, window: [42, 48], min: 0.58, max: 0.62}
  # on level ground the gait holds the speed (the paper's speed loop commands the swing rates);
  # the brake is for descents (slope_descent). The fuzzy PID brakes only to catch the start-up
  # overshoot (1.2-1.7 s) and the step down (24.0-24.4 s): mean 0.0027 over the run (1.9 % of
  # the time, at most 0.21). A speed loop that swings the legs flat out (2.0 rad/s both ways, no
  # pause) and holds the speed with the brake alone passed every other check here, and so did a
  # motor that never reads the commanded rates (2.0 rad/s, no pause): both brake 0.127 on
  # average, 93 % of the time.
  - {name: brake barely used (mean at most 0.02) - the gait holds the speed, kind: mean, signal: brake, max: 0.02}
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper names its motors (RE 35) but gives no rating; the bound is about 1.5 times the
  # larger of the shipped leg loops' figures here: pid 0.78 A, ff_pd 1.92 A (reversals as fast
  # as the supply allows, its current peaks at each one). The PID with a +-20 V square wave
  # alternating every 1 ms tick on top passed every other check here, drawing 11.5 A. The legs
  # swung flat out (the brake check above) draw 2.4 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
plots:
  - title: speed
    signals: [v, v_target]
  - title: swing rate and brake
    signals: [omega_in, brake]
