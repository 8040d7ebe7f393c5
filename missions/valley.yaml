# Mountains with a narrow, bending valley: the ridges on either side rise above the
# ceiling, so the only way from start to goal is along the valley floor, past a threat
# that narrows it further. Map units of 10 m.
name: valley
description: >
  Narrow bending valley between two ridges higher than the vehicle's ceiling, with one
  threat on the valley side; the planner must follow the bend.
frame:
  home: {latitude_deg: 46.5475, longitude_deg: 7.9833, altitude_m: 650.0}
  metres_per_unit: 10
start: [0, 0, 75]
goal: [0, 900, 75]
terrain:
  base: {a: 0.0, b: 0.3, c: 0.4, d: 0.6, e: 0.3, f: 0.4, g: 0.2,
         amplitude: 3, offset: 60, wavelength: 40}
  peaks:   # two ridges, 90 units either side of the centreline x = 130 sin(pi y / 900)
    - {center: [-90, 0], height: 260, spread: [40, 60]}
    - {center: [-50, 150], height: 260, spread: [40, 60]}
    - {center: [0, 300], height: 260, spread: [40, 60]}
    - {center: [40, 450], height: 260, spread: [40, 60]}
    - {center: [22, 600], height: 260, spread: [40, 60]}
    - {center: [-25, 750], height: 260, spread: [40, 60]}
    - {center: [-90, 900], height: 260, spread: [40, 60]}
    - {center: [90, 0], height: 260, spread: [40, 60]}
    - {center: [130, 150], height: 260, spread: [40, 60]}
    - {center: [180, 300], height: 260, spread: [40, 60]}
    - {center: [220, 450], height: 260, spread: [40, 60]}
    - {center: [202, 600], height: 260, spread: [40, 60]}
    - {center: [155, 750], height: 260, spread: [40, 60]}
    - {center: [90, 900], height: 260, spread: [40, 60]}
    # massifs beyond the ridges close the way around them
    - {center: [-200, 450], height: 260, spread: [60, 600]}
    - {center: [330, 450], height: 260, spread: [60, 600]}
threats:
  - {center: [155, 380], radius: 25, level: 6}
vehicle:
  cruise_speed_m_s: 45
  max_bank_deg: 30
  max_turn_deg: 60
  max_climb_deg: 4
  max_dive_deg: 6
  min_agl_m: 100
  max_altitude_m: 1800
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
  lateral_range: 250
mission:
  # The start is 100 m straight above home: the 180-degree turn back to it after a runway
  # climb-out (716 m across at R_min) does not fit between the ridges whichever way it
  # turns, so the take-off climbs a short way from the runway and spirals up to the start
  # near home (mission.takeoff.max_straight_climb_m; docs/flyable.md, "Spiral climb").
  takeoff: {}
simulation:
  aircraft: c172p              # the figures of docs and README were flown on it (auto would pick the sprinter)
