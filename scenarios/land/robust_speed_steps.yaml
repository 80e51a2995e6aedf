# yaml-language-server: $schema=../scenario.schema.json
# How robust is the fuzzy PID speed controller to the robot it drives? Monte Carlo over the
# plant: the platform's and the legs' weight (G_p, G: the robot's mass) and the rolling
# friction mu_roll, each sampled within +-10 % of Table 1 by a seeded Latin hypercube; a step
# of the target speed from 0.3 to 0.5 m/s at each point. The sweep reports the spread of the
# rise time and of the steady error over the points (sweep.json `spread`, sweep.png):
#     frobot sweep scenarios/land/robust_speed_steps.yaml --cluster local:2
# `frobot run` on this file runs the nominal robot (Table 1).
name: robust_speed_steps
description: fuzzy PID speed step 0.3 -> 0.5 m/s, mass and mu_roll sampled +-10 % (Latin hypercube)
duration: 20.0
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid}
setpoints:
  v_target: [[0, 0.3], [8, 0.5]]
log: [v, v_target, omega_in, brake, x]
log_interval: 0.005
checks:
  - name: rise time of the step to 0.5 m/s (10-90 %, period-averaged)
    kind: steps
    signal: v
    setpoint: v_target
    window: [7.9, 20]
    average: 0.95
    metric: rise_time
    max: 4.0
  - name: the step to 0.5 m/s settles within 6 s (20 % of the step, period-averaged)
    kind: steps
    signal: v
    setpoint: v_target
    window: [7.9, 20]
    average: 0.95
    tolerance: 0.20
    metric: settling_time
    max: 6.0
  - {name: holds 0.5 m/s, kind: mean, signal: v, window: [14, 20], min: 0.48, max: 0.52}
  # on level ground the gait holds the speed (the paper's speed loop commands the swing rates);
  # the brake is for descents (slope_descent). The fuzzy PID brakes only to catch the start-up
  # overshoot (1.2-1.7 s): mean 0.0033 over the run (2.4 % of the time) on the nominal robot, at
  # most 0.0036 over the sweep's 16 points. A speed loop that swings the legs flat out (2.0
  # rad/s both ways, no pause) and holds the speed with the brake alone passed every other check
  # here, and so did a motor that never reads the commanded rates (2.0 rad/s, no pause): both
  # brake 0.134 on average, 91 % of the time.
  - {name: brake barely used (mean at most 0.02) - the gait holds the speed, kind: mean, signal: brake, max: 0.02}
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper names its motors (RE 35) but gives no rating; the bound is about 1.5 times the
  # larger of the shipped leg loops' figures here: pid 0.74 A, ff_pd 1.87 A (reversals as fast
  # as the supply allows, its current peaks at each one). The PID with a +-20 V square wave
  # alternating every 1 ms tick on top passed every other check here, drawing 11.5 A. The legs
  # swung flat out (the brake check above) draw 2.4 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
plots:
  - title: speed
    signals: [v, v_target]
sweep:
  lhs:
    n: 16
    seed: 2016
    ranges:
      plant.G_p: {relative: 0.10}
      plant.G: {relative: 0.10}
      plant.mu_roll: {relative: 0.10}
  metrics:
    rise_time: {check: 0}                      # s, the worst step's (there is one)
    steady_error: {check: 2, minus: v_target}  # m/s, mean speed 14-20 s minus the target
  plot: [rise_time, steady_error]
