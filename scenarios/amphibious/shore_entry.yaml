# yaml-language-server: $schema=../scenario.schema.json
# Land to water: the robot (13 kg, the second generation) walks down the beach at the nominal
# swing; from x = 2 m a 0.5 m band where the wheels lose the ground as buoyancy takes over, water
# beyond. The same legs swing on; the caudal fins take over the propulsion. Slightly buoyant
# (13.2 kg displaced), fins neutral: it swims on just under the surface.
name: shore_entry
description: from land into water across a 0.5 m shoreline band, the same gait throughout
duration: 30.0
plant: {medium: 2, shore_x: 2.0, shore_band: 0.5, G_p: 112.7, displaced_mass: 13.2}
controllers:
  motor: {impl: pid}
  fins: {impl: constant}
setpoints: {omega_in: 1.17, omega_out: 0.975, depth_target: 0.0, roll_target: 0.0, pitch_target: 0.0}
log: [v, a, x, z, water, pitch, thrust, F_forward]
checks:
  - {name: in the water by the end, kind: final, signal: water, min: 1.0}
  - {name: 'no blow-up: speed within 0-1 m/s', kind: band, signal: v, min: -0.05, max: 1.0}
  - {name: 'speed continuous: acceleration within 3 m/s2', kind: band, signal: a, min: -3.0, max: 3.0}
  - {name: swims on at 0.4 +- 0.05 m/s, kind: mean, signal: v, window: [end-8, end], min: 0.35, max: 0.45}
  - {name: height stays sane, kind: band, signal: z, min: -0.5, max: 0.05}
plots:
  - {title: speed and water fraction, signals: [v, water]}
  - {title: height, signals: [z]}
