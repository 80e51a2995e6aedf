# yaml-language-server: $schema=../scenario.schema.json
# water/pitch.yaml on a robot whose restoring moment is a quarter less (metacentric height
# 1.5 cm, not 2: its ballast a little higher). On the nominal robot fins set from the target
# alone (a gain tuned to it, no IMU read) track the commanded pitch as well as a closed loop;
# here they overshoot it by a third and fail, while the fin PID and LQR still track it.
name: water_pitch_soft
description: commanded pitch 0.15 rad and back, by equal pectoral fin angles (a robot of 25 % less restoring moment)
duration: 25.0
plant: {medium: 1, G_p: 112.7, displaced_mass: 13.0, metacentric_height: 0.015, z0: -0.8}
controllers:
  motor: {impl: pid}
  fins: {impl: pid, params: {depth_control: false}}
setpoints:
  omega_in: 1.17
  omega_out: 0.975
  depth_target: 0.0
  roll_target: 0.0
  pitch_target: [[0, 0.0], [4, 0.15], [14, 0.0]]
log: [v, depth, imu_pitch, pitch_target, fin_l, fin_r]
checks:
  - {name: pitch 0.15 rad tracked (mean within 0.03), kind: mean, signal: imu_pitch, window: [9, 14], min: 0.12, max: 0.18}
  - {name: back to level, kind: mean, signal: imu_pitch, window: [20, 25], min: -0.03, max: 0.03}
plots:
  - {title: pitch, signals: [imu_pitch, pitch_target]}
  - {title: depth, signals: [depth]}
