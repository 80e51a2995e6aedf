# yaml-language-server: $schema=../scenario.schema.json
# Five motor commands lost on the way to the bridge: each is noticed by the deadline
# (reply_timeout) and asked for again; the controller answers a repeated tick from its cache,
# so nothing is computed twice and the numbers are those of the run without the fault.
name: drop_commands
description: 5 motor commands dropped at 3 s; policy wait; results as without the fault
duration: 6.0
controllers:
  motor: {impl: pid}
setpoints: {omega_in: 1.17, omega_out: 0.975}
log: [v, x, phi_l, u_motor_l, u_motor_r, brake]
log_interval: 0.005
faults:
  policy: wait
  reply_timeout: 0.2
  inject:
    - {action: drop, role: motor, at: 3.0, count: 5}
