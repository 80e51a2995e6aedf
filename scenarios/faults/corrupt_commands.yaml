# yaml-language-server: $schema=../scenario.schema.json
# Ten motor commands corrupted on the way (bytes flipped): each is rejected and counted, never
# applied; the deadline then asks for the tick again. Results as without the fault.
name: corrupt_commands
description: 10 motor commands corrupted at 2.5 s; policy wait; results as without the fault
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
    - {action: corrupt, role: motor, at: 2.5, count: 10}
