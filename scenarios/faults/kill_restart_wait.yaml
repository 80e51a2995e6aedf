# yaml-language-server: $schema=../scenario.schema.json
# A controller killed at 2 s and restarted 1 s (wall) later, policy wait: simulated time is held
# while it is gone; the new process is replayed every input its predecessor answered, so the
# run's numbers are those of the run without the fault, bit for bit.
name: kill_restart_wait
description: motor controller killed at 2 s and restarted; policy wait; results as without the fault
duration: 6.0
controllers:
  motor: {impl: pid}
setpoints: {omega_in: 1.17, omega_out: 0.975}
log: [v, x, phi_l, u_motor_l, u_motor_r, brake]
log_interval: 0.005
checks:  # the numbers as without the fault: the legs swing as commanded and the robot goes at the
  # speed they give (constant_swing's checks, over the 3 s after the fault); a frozen motor fails
  - {name: kick at omega_in (each stroke -3..+10 %), kind: swing, metric: inward_rate, setpoint: omega_in,
     signal: phi_l, window: [3, end], min: -0.03, max: 0.10}
  - {name: return at omega_out (each stroke -3..+10 %), kind: swing, metric: outward_rate, setpoint: omega_out,
     signal: phi_l, window: [3, end], min: -0.03, max: 0.10}
  - {name: steady speed plausible for this swing (eq. 12 - 0.466 m/s), kind: mean, signal: v, window: [3, end],
     min: 0.35, max: 0.52}
faults:
  policy: wait
  inject:
    - {action: kill, role: motor, at: 2.0, restart_after: 1.0}
