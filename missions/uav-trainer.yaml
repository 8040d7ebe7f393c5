# The paper's battlefield (missions/paper.yaml: its threats and terrain) flown by a small
# electric UAV at 20 m/s: `aircraft: auto` picks the 2 m trainer (flightsim/models).
name: uav-trainer
description: >
  The paper's reconstructed battlefield for a 2 m electric trainer at 20 m/s: 8 deg climb,
  7 deg dive, 35 deg bank.
frame:
  home: {latitude_deg: 47.397742, longitude_deg: 8.545594, altitude_m: 497.5}
  metres_per_unit: 50          # map unit -> metres, horizontally and vertically
start: [0, 0, 30]              # map units; z is altitude above mean sea level
goal: [65, 100, 30]
terrain:
  base: {a: 1.0, b: 0.6, c: 0.4, d: 0.5, e: 0.5, f: 0.45, g: 0.3,
         amplitude: 1.2, offset: 7.5, wavelength: 6.0}
  peaks:
    - {center: [30, 82], height: 22, spread: [9, 8]}
    - {center: [8, 50], height: 19, spread: [10, 7]}
    - {center: [62, 52], height: 21, spread: [7, 11]}
threats:                       # centre and radius in map units, level t_k of eq. (4)
  - {center: [15, 24], radius: 9, level: 5}
  - {center: [38, 50], radius: 12, level: 8}
  - {center: [49, 74], radius: 9, level: 4}
  - {center: [20, 62], radius: 8, level: 6}
  - {center: [59, 88], radius: 6, level: 3}
  - {center: [52, 28], radius: 10, level: 5}
vehicle:                       # a 2 m electric trainer's class
  cruise_speed_m_s: 20
  max_bank_deg: 35
  max_turn_deg: 60
  max_climb_deg: 8
  max_dive_deg: 7
  min_agl_m: 100
  max_altitude_m: 2500
  threat_margin_m: 100
weights: {length: 0.5, height: 0.3, threat: 0.2}
planner:
  algorithm: cde
  waypoints: 10                # D = 2 x 10 = 20
  population: 60
  generations: 200
  F: 0.5
  CR: 0.9
  seed: 1
  lateral_range: 45
simulation:
  aircraft: auto                # the trainer (docs/flightsim.md, the UAV airframes)
