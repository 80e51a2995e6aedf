# yaml-language-server: $schema=../scenario.schema.json
# The paper's claim for its outer loop: "Conventional PID controller is not able to yield
# satisfactory stable velocity control", hence the fuzzy PID. Both speed controllers on the
# same targets, same base gains; smoothness = standard deviations in the steady state of the
# speed, of its period mean, and of the swing rate commanded. Compare with
#     frobot sweep scenarios/land/pid_vs_fuzzy.yaml
name: pid_vs_fuzzy
description: plain PID against fuzzy PID speed control, same target and base gains
duration: 30.0
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid}
setpoints:
  v_target: [[0, 0.4], [10, 0.55]]
log: [v, v_target, omega_in, x]
log_interval: 0.005
checks:
  - {name: speed std in steady state, kind: std, signal: v, window: [end-12, end], max: 0.05}
  - name: period-mean speed std in steady state (what the controller adds to the stroke's ripple)
    kind: std
    signal: v
    average: 0.8
    window: [end-12, end]
    max: 0.01
  - {name: swing rate std in steady state (actuator activity), kind: std, signal: omega_in, window: [end-12, end], max: 0.2}
  - {name: mean speed 0.55 +- 0.02 m/s, kind: mean, signal: v, window: [end-12, end], min: 0.53, max: 0.57}
  - name: settling after the step to 0.55 m/s (20 % of the step, period-averaged)
    kind: steps
    signal: v
    setpoint: v_target
    window: [9.9, end]
    average: 0.8
    tolerance: 0.2
    max: 8.0
  - name: overshoot after the step to 0.55 m/s
    kind: steps
    signal: v
    setpoint: v_target
    window: [9.9, end]
    average: 0.8
    tolerance: 0.2
    metric: overshoot
    max: 60.0
sweep:
  controllers.speed.impl: [pid, fuzzy_pid]
plots:
  - title: speed
    signals: [v, v_target]
