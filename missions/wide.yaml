# A wide threat field crossed with 25 waypoints (D = 50 on the paper's encoding, 75 on
# the default planner's): twenty threats scattered over a 30 km x 12 km field, drawn once
# from numpy.random.default_rng(20261213) (radius 4-9 units, level 2-8, at least 6 units
# apart), over rolling low terrain. Map units of 100 m.
name: wide
description: >
  Wide threat field, 30 km from start to goal, twenty threats scattered across it;
  25 interior waypoints.
frame:
  home: {latitude_deg: -35.363262, longitude_deg: 149.165237, altitude_m: 584.0}
  metres_per_unit: 100
start: [0, 0, 8]
goal: [300, 20, 8]
terrain:
  base: {a: 0.5, b: 0.8, c: 0.6, d: 0.7, e: 0.4, f: 0.5, g: 0.3,
         amplitude: 0.4, offset: 5.0, wavelength: 9}
threats:
  - {center: [222.7, -49.1], radius: 5.6, level: 6}
  - {center: [129.8, -43.6], radius: 5.1, level: 7}
  - {center: [98.9, 54.1], radius: 5.0, level: 3}
  - {center: [271.4, 34.1], radius: 5.1, level: 4}
  - {center: [127.3, -22.1], radius: 8.0, level: 2}
  - {center: [189.8, -23.7], radius: 7.3, level: 4}
  - {center: [218.1, 38.2], radius: 4.3, level: 4}
  - {center: [73.3, -22.3], radius: 8.7, level: 7}
  - {center: [239.5, 17.8], radius: 6.7, level: 6}
  - {center: [139.5, 67.1], radius: 6.1, level: 7}
  - {center: [252.6, 37.1], radius: 4.8, level: 7}
  - {center: [42.5, 65.6], radius: 6.5, level: 4}
  - {center: [187.6, 42.4], radius: 6.3, level: 4}
  - {center: [211.5, -25.2], radius: 8.4, level: 2}
  - {center: [88.7, -38.0], radius: 6.2, level: 3}
  - {center: [34.3, 27.7], radius: 4.6, level: 3}
  - {center: [39.8, -23.7], radius: 7.0, level: 3}
  - {center: [49.6, 2.8], radius: 4.3, level: 4}
  - {center: [63.7, -47.4], radius: 4.2, level: 3}
  - {center: [54.2, 44.2], radius: 8.7, level: 8}
vehicle:
  cruise_speed_m_s: 45
  max_bank_deg: 30
  max_turn_deg: 60
  max_climb_deg: 4
  max_dive_deg: 6
  min_agl_m: 100
  # Planned 15 m higher still: ArduPlane's TECS trails the climbs over the rising ground
  # by up to 10 m (the flight of this mission at agl_margin_m 0 went to 93.7 m).
  agl_margin_m: 15
  max_altitude_m: 1500
  threat_margin_m: 100
weights: {length: 0.5, height: 0.3, threat: 0.2}
planner:
  algorithm: default
  waypoints: 25
  population: 60
  generations: 400
  F: 0.5
  CR: 0.9
  seed: 1
  lateral_range: 60
simulation:
  aircraft: c172p              # the figures of docs and README were flown on it (auto would pick the sprinter)
