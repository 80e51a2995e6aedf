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
plots:
  - title: path
    kind: xy
    signals: [x, y]
  - title: speed
    signals: [v, v_target]
  - title: rudder and lateral error
    signals: [rudder, track_error]
