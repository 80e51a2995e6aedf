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
  # on level ground the gait holds the speed (the paper's speed loop commands the swing rates);
  # the brake is for descents (slope_descent). The fuzzy PID brakes only to catch the start-up
  # overshoot (1.2-1.7 s) and the step down (24.0-24.4 s): mean 0.0027 over the run (1.9 % of
  # the time); the plain PID 0.0024. A speed loop that swings the legs flat out (2.0 rad/s both
  # ways, no pause) and holds the speed with the brake alone passed every other check here, and
  # so did a motor that never reads the commanded rates (2.0 rad/s, no pause): both brake 0.127
  # on average, 93 % of the time.
  - {name: brake barely used (mean at most 0.02) - the gait holds the speed, kind: mean, signal: brake, max: 0.02}
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper names its motors (RE 35) but gives no rating; the bound is about 1.5 times the
  # larger of the shipped leg loops' figures here: pid 0.78 A, ff_pd 1.92 A (reversals as fast
  # as the supply allows, its current peaks at each one). The PID with a +-20 V square wave
  # alternating every 1 ms tick on top passed every other check here, drawing 11.5 A. The legs
  # swung flat out (the brake check above) draw 2.4 A. The plain PID speed loop: 0.78 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
sweep:
  controllers.speed.impl: [pid, fuzzy_pid]
plots:
  - title: speed
    signals: [v, v_target]
  - title: swing rate
    signals: [omega_in, omega_out]
