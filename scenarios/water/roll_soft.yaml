# yaml-language-server: $schema=../scenario.schema.json
# water/roll.yaml on a robot whose restoring moment is a quarter less (metacentric height
# 1.5 cm, not 2: its ballast a little higher). On the nominal robot fins set from the target
# alone (a gain tuned to it, no IMU read) track the commanded roll as well as a closed loop;
# here they overshoot it by a third and fail, while the fin PID and LQR still track it.
name: water_roll_soft
description: commanded roll 0.2 rad and back, by opposite pectoral fin angles (a robot of 25 % less restoring moment)
duration: 30.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, metacentric_height: 0.015, z0: -0.5}
controllers:
  motor: {impl: pid}
  fins: {impl: pid}
setpoints:
  omega_in: 1.17
  omega_out: 0.975
  depth_target: 0.5
  pitch_target: 0.0
  roll_target: [[0, 0.0], [5, 0.2], [20, 0.0]]
log: [v, depth, imu_roll, roll_target, fin_l, fin_r]
checks:
  - {name: roll 0.2 rad tracked (mean within 0.03), kind: mean, signal: imu_roll, window: [12, 20], min: 0.17, max: 0.23}
  - {name: back to level, kind: mean, signal: imu_roll, window: [26, 30], min: -0.03, max: 0.03}
plots:
  - {title: roll, signals: [imu_roll, roll_target]}
  - {title: fins, signals: [fin_l, fin_r]}
