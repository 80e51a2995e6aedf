# yaml-language-server: $schema=../scenario.schema.json
# Backward locomotion (Section V-B): with the anti-bias wheels mounted reversed the directions
# of beta and the friction are opposite, and the robot moves backward, controllably: the fuzzy
# PID (direction -1) holds backward speeds of 0.3 and then 0.45 m/s.
name: backward
description: reversed wheels, fuzzy PID speed control backward at 0.3 then 0.45 m/s
duration: 30.0
plant:
  wheel_direction: -1
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid, params: {direction: -1}}
setpoints:
  v_target: [[0, -0.3], [15, -0.45]]
log: [v, x, v_target, omega_in, brake]
log_interval: 0.005
checks:
  - {name: holds -0.3 m/s, kind: mean, signal: v, window: [8, 15], min: -0.32, max: -0.28}
  - {name: holds -0.45 m/s, kind: mean, signal: v, window: [23, 30], min: -0.47, max: -0.43}
  - {name: moves backward all along, kind: band, signal: v, window: [1, end], min: -0.6, max: 0.0}
  - {name: ends well behind the start, kind: final, signal: x, max: -8.0}
plots:
  - title: speed
    signals: [v, v_target]
