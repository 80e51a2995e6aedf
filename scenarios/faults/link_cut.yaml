# yaml-language-server: $schema=../scenario.schema.json
# The link of the motor controller's host cut for 1.5 s (wall) at 2 s. Needs hosts to cut:
#     frobot run scenarios/faults/link_cut.yaml --netns        (as root)
# Lockstep with policy wait: the bridge notices by the deadline (0.5 s), keeps asking, and goes
# on when the link is back; TCP delivers what was held, so the numbers are those of the run
# without the cut. (Cut longer than the Zenoh lease, 10 s, and the token drops: a `left` fault.)
name: link_cut
description: the motor host's link cut for 1.5 s at 2 s; policy wait; results as without the fault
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
  reply_timeout: 0.5
  inject:
    - {action: cut, role: motor, at: 2.0, duration: 1.5}
