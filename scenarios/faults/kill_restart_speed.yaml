# yaml-language-server: $schema=../scenario.schema.json
# The fuzzy PID speed controller (20 ms, stateful: integral, speed history, brake latch) killed
# and restarted while the motor controller runs on: after the replay it goes on exactly where
# it was.
name: kill_restart_speed
description: speed controller killed at 3 s and restarted; policy wait; results as without the fault
duration: 6.0
controllers:
  motor: {impl: pid}
  speed: {impl: fuzzy_pid}
setpoints: {v_target: 0.5}
log: [v, x, omega_in, brake]
log_interval: 0.005
checks:  # the numbers as without the fault: the speed loop holds its target after the restart
  # (fuzzy_pid_target's band, over the 3 s after the fault); a speed controller that stops fails
  - {name: tracks the target after the restart (mean 0.5 +- 0.03 m/s), kind: mean, signal: v, window: [3, end],
     min: 0.47, max: 0.53}
  - {name: speed within 0.40-0.60 m/s (the stroke's own ripple), kind: band, signal: v, window: [3, end],
     min: 0.40, max: 0.60}
faults:
  policy: wait
  inject:
    - {action: kill, role: speed, at: 3.0, restart_after: 0.5}
