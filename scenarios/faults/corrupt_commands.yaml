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
  reply_timeout: 0.2
  inject:
    - {action: corrupt, role: motor, at: 2.5, count: 10}
