# yaml-language-server: $schema=../scenario.schema.json
# "The turning radius is about 0.5 m" (Section V-D): full rudder (0.75 rad) at a steady swing.
# The radius is the least-squares circle through the path once the turn is steady.
name: turning_radius
description: full rudder at a steady swing; turning radius against the paper's 0.5 m
duration: 20.0
controllers:
  motor: {impl: pid}
setpoints:
  omega_in: 1.17
  omega_out: 0.975
  rudder: 0.75
log: [v, x, y, psi, yaw_rate, rudder]
checks:
  - {name: turning radius about 0.5 m (+-10 %), kind: turn_radius, signal: x, window: [5, end], min: 0.45, max: 0.55}
plots:
  - {title: path, kind: xy, signals: [x, y]}
