# yaml-language-server: $schema=../scenario.schema.json
# The paper's Fig. 17: getting down a 9 m slope with the legs kept at phi = pi/5, with the brake
# controlled (this file) and without (slope_descent_free.yaml). The paper does not give the
# slope's angle; we take 5 deg. The fuzzy PID holds 0.5 m/s by the brake alone: with the legs
# still, swinging slower cannot slow the robot, so it brakes.
name: slope_descent
description: Fig. 17, 9 m descent at 5 deg, legs held at pi/5, brake controlled to 0.5 m/s
duration: 25.0
plant:
  slope: -0.087266         # 5 deg downhill along +x
  slope_start: 0.0
  slope_length: 9.0
  phi_l0: 0.628319         # pi/5
  phi_r0: 0.628319
controllers:
  motor: {impl: pid, params: {hold_angle: 0.628319}}
  speed: {impl: fuzzy_pid}
setpoints:
  v_target: 0.5
log: [v, x, brake, pitch, phi_l, v_target]
log_interval: 0.005
checks:
  - name: speed held below 0.70 m/s on the slope (it accelerates from rest at 0.66 m/s2)
    kind: band
    signal: v
    window: [0, 17]
    min: 0.0
    max: 0.70
  - name: speed within 0.45-0.55 m/s once the brake has caught it
    kind: band
    signal: v
    window: [3, 17]
    min: 0.45
    max: 0.55
  - name: mean speed on the slope near 0.5 m/s
    kind: mean
    signal: v
    window: [3, 17]
    min: 0.48
    max: 0.52
  - name: the legs stay at pi/5
    kind: band
    signal: phi_l
    min: 0.61
    max: 0.645
plots:
  - title: speed and brake
    signals: [v, brake]
