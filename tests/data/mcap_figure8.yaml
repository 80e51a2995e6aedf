# For tests/test_mcap.py: the first 3 s of figure8 with every role's signals logged, the CCD
# frame (an array: ccd_0 .. ccd_127) among them, and one check that passes and one that fails.
name: mcap_figure8
description: figure8's start, for the MCAP log tests
duration: 3.0
plant:
  track: 3
  track_size: 3.0
  x0: 1.65132
  y0: 1.5
  psi0: 0.0
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid}
  steering: {impl: ccd_pd}
setpoints:
  v_target: 0.47
log: [v, x, y, psi, phi_l, phi_r, ccd, rudder, line_lost, omega_in, omega_out, brake, u_motor_l, v_target]
log_interval: 0.01
checks:
  - {name: never loses the line, kind: band, signal: line_lost, min: 0.0, max: 0.0}
  - {name: already at 2 m/s (fails on purpose), kind: final, signal: v, min: 2.0}
plots: []
