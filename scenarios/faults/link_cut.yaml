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
faults:
  policy: wait
  reply_timeout: 0.5
  inject:
    - {action: cut, role: motor, at: 2.0, duration: 1.5}
