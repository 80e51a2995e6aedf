# yaml-language-server: $schema=../scenario.schema.json
# The paper's Fig. 14: omega_out = 0.78 rad/s, omega_in from 0.78 to 2.34 rad/s; steady speed
# against the paper's fits, eq. (12). Run the sweep with
#     frobot sweep scenarios/land/omega_in_sweep.yaml
# `frobot run` on this file runs one point (omega_in = 1.56).
#
# The fit is the paper's *simulation* of its own equations; it matches our FMU within 10 % with
# the gait the equations assume: no pause (pause: 0). With the 150 ms pause the paper used on
# the robot, the FMU is 6-22 % below the fit (see docs/fidelity.md).
name: omega_in_sweep
description: Fig. 14, steady speed against omega_in (omega_out = 0.78 rad/s)
duration: 24.0
controllers:
  motor: {impl: pid, params: {pause: 0.0}}
setpoints:
  omega_in: 1.56
  omega_out: 0.78
log: [v, x, phi_l]
log_interval: 0.005
checks:
  - name: steady speed within 10 % of the simulation fit (12)
    kind: paper_fit
    fit: eq12_sim
    signal: v
    window: [end-12, end]
    min: -0.10
    max: 0.10
sweep:
  setpoints.omega_in: [0.78, 1.17, 1.56, 1.95, 2.34]
plots:
  - title: speed
    signals: [v]
