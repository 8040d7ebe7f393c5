# A goal inside a ring of ten threats, open only on its far side (east, away from the
# start): a path must pass the ring and turn back into the gap. The paper's encoding (one
# waypoint per plane across the start-goal axis) cannot approach from behind; the
# default planner's free waypoints can. Map units of 50 m.
name: ring
description: >
  Goal in a ring of threats open away from the start; the only way in is from the far
  side.
frame:
  home: {latitude_deg: 47.397742, longitude_deg: 8.545594, altitude_m: 497.5}
  metres_per_unit: 50
start: [0, 0, 30]
goal: [100, 0, 30]
terrain:
  base: {a: 1.0, b: 0.6, c: 0.4, d: 0.5, e: 0.5, f: 0.45, g: 0.3,
         amplitude: 1.2, offset: 7.5, wavelength: 6.0}
threats:   # radius 7 at 25 units from the goal, every 30 degrees from 45 to 315
  - {center: [117.7, 17.7], radius: 7, level: 5}
  - {center: [106.5, 24.1], radius: 7, level: 5}
  - {center: [93.5, 24.1], radius: 7, level: 5}
  - {center: [82.3, 17.7], radius: 7, level: 5}
  - {center: [75.9, 6.5], radius: 7, level: 5}
  - {center: [75.9, -6.5], radius: 7, level: 5}
  - {center: [82.3, -17.7], radius: 7, level: 5}
  - {center: [93.5, -24.1], radius: 7, level: 5}
  - {center: [106.5, -24.1], radius: 7, level: 5}
  - {center: [117.7, -17.7], radius: 7, level: 5}
vehicle:
  cruise_speed_m_s: 45
  max_bank_deg: 30
  max_turn_deg: 60
  max_climb_deg: 4
  max_dive_deg: 6
  min_agl_m: 100
  max_altitude_m: 2500
  threat_margin_m: 100
weights: {length: 0.5, height: 0.3, threat: 0.2}
planner:
  algorithm: default
  waypoints: 16
  population: 60
  generations: 300
  F: 0.5
  CR: 0.9
  seed: 1
  lateral_range: 50
simulation:
  aircraft: c172p              # the figures of docs and README were flown on it (auto would pick the sprinter)
