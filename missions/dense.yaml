# A dense threat field over gentle terrain: fourteen threats of mixed level and radius,
# so every route threads several gaps. Map units of 100 m.
name: dense
description: >
  Dense threat field: fourteen circular threats between start and goal over rolling
  low terrain; the straight line crosses five of them.
frame:
  home: {latitude_deg: -35.363262, longitude_deg: 149.165237, altitude_m: 584.0}
  metres_per_unit: 100
start: [0, 0, 8]
goal: [70, 45, 8]
terrain:
  base: {a: 0.5, b: 0.8, c: 0.6, d: 0.7, e: 0.4, f: 0.5, g: 0.3,
         amplitude: 0.4, offset: 5.0, wavelength: 7}
threats:
  - {center: [9, 9], radius: 3.5, level: 4}
  - {center: [15, 2], radius: 3, level: 3}
  - {center: [20, 15], radius: 4.2, level: 6}
  - {center: [26, 24], radius: 3, level: 2}
  - {center: [30, 9], radius: 3.8, level: 5}
  - {center: [35, 20], radius: 2.8, level: 7}
  - {center: [36, 33], radius: 3.5, level: 4}
  - {center: [43, 27], radius: 3, level: 3}
  - {center: [45, 14], radius: 4, level: 6}
  - {center: [52, 34], radius: 3.3, level: 5}
  - {center: [55, 23], radius: 3, level: 4}
  - {center: [61, 41], radius: 2.8, level: 3}
  - {center: [62, 30], radius: 2.6, level: 8}
  - {center: [12, 22], radius: 3.2, level: 5}
vehicle:
  cruise_speed_m_s: 45
  max_bank_deg: 30
  max_turn_deg: 60
  max_climb_deg: 4
  max_dive_deg: 6
  min_agl_m: 100
  max_altitude_m: 1500
  threat_margin_m: 100
weights: {length: 0.5, height: 0.3, threat: 0.2}
planner:
  algorithm: cde
  waypoints: 10
  population: 60
  generations: 400              # a harder field than the paper's: 30 of 30 seeds feasible at 400
  F: 0.5
  CR: 0.9
  seed: 1
  lateral_range: 25
simulation:
  aircraft: c172p              # the figures of docs and README were flown on it (auto would pick the sprinter)
