# yaml-language-server: $schema=../scenario.schema.json
# Every motor command held 2 ms on the way for 0.5 s of simulated time. Lockstep waits for it:
# the run takes longer, the numbers do not change. Under --realtime the same delay makes
# deadline misses (the command of a 1 ms controller arrives after its next tick).
name: delay_commands
description: motor commands delayed 2 ms each for 0.5 s at 1 s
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
    - {action: delay, role: motor, at: 1.0, duration: 0.5, delay: 0.002}
