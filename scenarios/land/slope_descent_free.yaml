# yaml-language-server: $schema=../scenario.schema.json
# Fig. 17 without the brake control: the same 9 m, 5 deg descent with the legs held at pi/5.
# The anti-bias wheels cannot be stopped from rolling, so the speed grows down the slope.
name: slope_descent_free
description: Fig. 17, 9 m descent at 5 deg, legs held at pi/5, no brake control
duration: 10.0
plant:
  slope: -0.087266
  slope_start: 0.0
  slope_length: 9.0
  phi_l0: 0.628319
  phi_r0: 0.628319
controllers:
  motor: {impl: pid, params: {hold_angle: 0.628319}}
  speed: {impl: fuzzy_pid, params: {brake_enable: false}}
setpoints:
  v_target: 0.5
log: [v, x, brake, pitch, v_target]
log_interval: 0.005
checks:
  - name: the speed grows past 2 m/s down the slope
    kind: reach
    signal: v
    level: 2.0
    max: 6.0
  - name: no brake applied
    kind: band
    signal: brake
    min: 0.0
    max: 0.0
plots:
  - title: speed
    signals: [v]
