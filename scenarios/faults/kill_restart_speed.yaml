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
faults:
  policy: wait
  inject:
    - {action: kill, role: speed, at: 3.0, restart_after: 0.5}
