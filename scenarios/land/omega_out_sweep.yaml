# yaml-language-server: $schema=../scenario.schema.json
# The paper's Fig. 15: omega_in = 0.78 rad/s, omega_out from 0.78 to 1.755 rad/s; steady speed
# against the paper's fits, eq. (12). Run the sweep with
#     frobot sweep scenarios/land/omega_out_sweep.yaml
# Gait without the pause, as the paper's equations assume (see omega_in_sweep.yaml).
name: omega_out_sweep
description: Fig. 15, steady speed against omega_out (omega_in = 0.78 rad/s)
duration: 24.0
controllers:
  motor: {impl: pid, params: {pause: 0.0}}
setpoints:
  omega_in: 0.78
  omega_out: 1.17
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
  setpoints.omega_out: [0.78, 1.0, 1.17, 1.4, 1.56, 1.755]
plots:
  - title: speed
    signals: [v]
