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
plots:
  - title: speed
    signals: [v, v_target]
  - title: swing rate and brake
    signals: [omega_in, brake]
