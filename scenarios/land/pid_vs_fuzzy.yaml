# yaml-language-server: $schema=../scenario.schema.json
# The paper's claim for its outer loop: "Conventional PID controller is not able to yield
# satisfactory stable velocity control", hence the fuzzy PID. A fair comparison: each speed
# controller tuned for the same objective, the ITAE of the speed steps (controllers/
# speed_design.py), then both on the same steps from rest: rise, overshoot and settling of each
# step (python-control's step_info on the period-mean speed), the ripple and the period-mean's
# spread at each level. Compare with
#     frobot sweep scenarios/land/pid_vs_fuzzy.yaml
# (docs/fidelity.md has the table; tests/test_land_experiments.py asserts it.)
name: pid_vs_fuzzy
description: plain PID against fuzzy PID speed control, each tuned for the ITAE of the same steps
duration: 48.0
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid}
setpoints:
  v_target: [[0, 0.3], [12, 0.5], [24, 0.4], [36, 0.6]]
log: [v, v_target, omega_in, omega_out, pause, brake, x]
log_interval: 0.005
checks:
  - {name: rise time of each step, kind: steps, signal: v, setpoint: v_target, window: [11.9, end],
     average: 0.95, tolerance: 0.20, metric: rise_time, max: 3.0}
  - {name: overshoot of each step, kind: steps, signal: v, setpoint: v_target, window: [11.9, end],
     average: 0.95, tolerance: 0.20, metric: overshoot, max: 100.0}
  - {name: settling of each step (20 % of the step), kind: steps, signal: v, setpoint: v_target,
     window: [11.9, end], average: 0.95, tolerance: 0.20, metric: settling_time, max: 6.0}
  - {name: ripple at 0.6 m/s (speed std), kind: std, signal: v, window: [end-6, end], max: 0.05}
  - {name: period-mean speed std at 0.6 m/s, kind: std, signal: v, average: 0.95, window: [end-6, end], max: 0.01}
  - {name: holds 0.6 m/s, kind: mean, signal: v, window: [end-6, end], min: 0.58, max: 0.62}
sweep:
  controllers.speed.impl: [pid, fuzzy_pid]
plots:
  - title: speed
    signals: [v, v_target]
  - title: swing rate
    signals: [omega_in, omega_out]
