# yaml-language-server: $schema=../scenario.schema.json
# The paper's trajectory experiment (Fig. 23): an 8-shaped line on the floor, seen by the
# linear CCD and followed with the front rudder while the fuzzy PID holds 0.47 m/s. "The
# velocity is controlled within 0.40-0.55 m/s, and the average velocity is about 0.47 m/s."
# Track: lemniscate of Gerono x = a sin t, y = a sin t cos t with a = 3 m: 6 m by 3 m, about
# 18.3 m a lap (6.10 a), tightest radius 0.63 m (0.21 a) near the top and bottom of each lobe (the
# robot turns no tighter than 0.5 m). Start: the front wheel on the top of the right lobe, heading +x.
# The speed checks are the paper's. On this flat floor a fixed gait that makes 0.47 m/s (speed
# impl constant, omega_in 1.38, omega_out 0.78, pause 0.15) passes them too: they test the
# steering's trajectory more than the speed loop, whose own tests are speed_steps, pid_vs_fuzzy,
# fuzzy_pid_target and robust_speed_steps (a fixed gait fails those).
name: figure8
description: Fig. 23, 8-shaped line following at 0.47 m/s, CCD steering and fuzzy PID speed
duration: 85.0
plant:
  track: 3
  track_size: 3.0
  x0: 1.65132        # leg wheels 0.47 m behind the front wheel at (2.12132, 1.5)
  y0: 1.5
  psi0: 0.0
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid}
  steering: {impl: ccd_pd}
setpoints:
  v_target: 0.47
log: [v, x, y, psi, distance, rudder, line_lost, track_error, omega_in, v_target]
log_interval: 0.01
checks:
  - {name: speed within 0.40-0.55 m/s after the start-up, kind: band, signal: v, window: [6, end], min: 0.40, max: 0.55}
  - {name: mean speed 0.47 +- 0.02 m/s after the start-up, kind: mean, signal: v, window: [6, end], min: 0.45, max: 0.49}
  - {name: the steering never says it lost the line (its own word; track_error below is the truth), kind: band, signal: line_lost, min: 0.0, max: 0.0}
  - {name: front wheel within 8 cm of the line, kind: band, signal: track_error, min: -0.08, max: 0.08}
  - {name: lateral error std, kind: std, signal: track_error, window: [6, end], max: 0.03}
  - {name: at least two laps (36.6 m), kind: final, signal: distance, min: 36.6}
  # on level ground the gait holds the speed (the paper's speed loop commands the swing rates);
  # the brake is for descents (slope_descent). The fuzzy PID never brakes on the figure 8 (mean
  # 0). A speed loop that swings the legs flat out (2.0 rad/s both ways, no pause) and holds the
  # speed with the brake alone passed every other check here, and so did a motor that never
  # reads the commanded rates (2.0 rad/s, no pause): both brake 0.139 on average, 98 % of the
  # time.
  - {name: brake barely used (mean at most 0.02) - the gait holds the speed, kind: mean, signal: brake, max: 0.02}
  # the motors' effort: each motor's RMS current over the run, its winding's heating (I^2 R).
  # The paper names its motors (RE 35) but gives no rating; the bound is about 1.5 times the
  # larger of the shipped leg loops' figures here: pid 0.74 A, ff_pd 1.88 A (reversals as fast
  # as the supply allows, its current peaks at each one). The PID with a +-20 V square wave
  # alternating every 1 ms tick on top passed every other check here, drawing 11.5 A. The legs
  # swung flat out (the brake check above) draw 2.4 A.
  - {name: left motor's RMS current at most 3.0 A, kind: rms, signal: i_l, max: 3.0}
  - {name: right motor's RMS current at most 3.0 A, kind: rms, signal: i_r, max: 3.0}
plots:
  - title: path
    kind: xy
    signals: [x, y]
  - title: speed
    signals: [v, v_target]
  - title: rudder and lateral error
    signals: [rudder, track_error]
