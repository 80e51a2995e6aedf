# yaml-language-server: $schema=../scenario.schema.json
# The paper's Fig. 16: omega_in = 1.56 rad/s on slopes of 0-5 deg; the robot "can't climb up the
# slope if alpha >= 4 deg". `frobot run` runs the 3 deg point (it climbs); the whole figure:
#     frobot sweep scenarios/land/slope_climb.yaml
# "Climbs" here: mean speed up the slope over the last 10 s of at least 0.02 m/s;
# "cannot": mean speed at most 0 (it stalls or slides back).
name: slope_climb
description: Fig. 16, velocity responses with different slope angles at omega_in = 1.56 rad/s
duration: 20.0
plant:
  slope: 0.05236          # 3 deg
controllers:
  motor: {impl: pid}
setpoints:
  omega_in: 1.56
  omega_out: 0.78
log: [v, x, phi_l, pitch]
log_interval: 0.005
checks:
  - name: climbs (mean speed 10-20 s at least 0.02 m/s)
    kind: mean
    signal: v
    window: [end-10, end]
    min: 0.02
sweep:                    # 0, 1, 2, 3 deg climb; 4 and 5 deg do not
  plant.slope: [0.0, 0.017453, 0.034907, 0.05236, 0.069813, 0.087266]
  checks.0.name: [climbs at 0 deg, climbs at 1 deg, climbs at 2 deg, climbs at 3 deg,
                  cannot climb at 4 deg, cannot climb at 5 deg]
  checks.0.min: [0.02, 0.02, 0.02, 0.02, -.inf, -.inf]
  checks.0.max: [.inf, .inf, .inf, .inf, 0.0, 0.0]
plots:
  - title: speed
    signals: [v]
