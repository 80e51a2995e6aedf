# yaml-language-server: $schema=../scenario.schema.json
# A controller killed (SIGKILL) mid-run with policy stop: the bridge notices by liveliness,
# applies the safe state (motors 0 V, brake on, fins and rudder neutral) and ends with exit 1.
name: kill_stop
description: motor controller killed at 2 s; policy stop
duration: 6.0
controllers:
  motor: {impl: pid}
setpoints: {omega_in: 1.17, omega_out: 0.975}
log: [v, x, phi_l, u_motor_l, u_motor_r, brake]
log_interval: 0.005
faults:
  policy: stop
  inject:
    - {action: kill, role: motor, at: 2.0}
