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
faults:
  policy: wait
  inject:
    - {action: kill, role: motor, at: 2.0, restart_after: 1.0}
