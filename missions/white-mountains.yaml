# Real terrain: the Israel River valley east of Whitefield, New Hampshire, between the
# Pliny and Crescent ranges (north) and the Dartmouth range (south), from above the valley
# west of Jefferson to the slopes above Randolph; take-off from runway 10 of Mount
# Washington Regional Airport (KHIE). The start lies on the way from home to the goal,
# beyond the climb-out (5.5 km at 4 deg to 700 m), so the aircraft arrives there nearly on
# the first leg's heading.
#
# Elevation: NASA SRTM3 (Shuttle Radar Topography Mission, 3 arc-second, version 2.1),
# tile N44W072, public domain (a U.S. Government work); the tile as shipped in
# test_files/N44W072.hgt of github.com/tkrajina/srtm.py (Apache-2.0 code, the data is
# NASA's), cropped to 71.62-71.22 W, 44.28-44.47 N (data/white-mountains-srtm3.tif, 90 KB).
# The zones (data/white-mountains-zones.geojson) are ILLUSTRATIVE, not real airspace.
name: white-mountains
description: >
  Real SRTM terrain in the White Mountains (New Hampshire): from above the Israel River
  valley to the slopes above Randolph, around two no-fly polygons (one with a ceiling),
  past a threat circle, inside an operating-area inclusion fence.
frame:
  home: {latitude_deg: 44.3675, longitude_deg: -71.5447, altitude_m: 318}  # KHIE; SRTM ground 317.3 m
  metres_per_unit: 50          # the cost's units (the paper's scale); positions are geographic
start: {latitude_deg: 44.3782, longitude_deg: -71.4453, altitude_m: 700}
goal: {latitude_deg: 44.395, longitude_deg: -71.290, agl_m: 300}
terrain:
  dem: data/white-mountains-srtm3.tif
zones: data/white-mountains-zones.geojson
threats:                       # geographic, radius in metres (illustrative, like the zones)
  - {latitude_deg: 44.365, longitude_deg: -71.420, radius_m: 500, level: 4}
vehicle:                       # JSBSim c172p, flown at 45 m/s (flightsim)
  cruise_speed_m_s: 45
  max_bank_deg: 30
  max_turn_deg: 60
  max_climb_deg: 4
  max_dive_deg: 6
  min_agl_m: 100
  max_altitude_m: 1600
  threat_margin_m: 100
weights: {length: 0.5, height: 0.3, threat: 0.2}
planner:
  algorithm: cde
  waypoints: 10
  population: 60
  generations: 300
  F: 0.5
  CR: 0.9
  seed: 1
  lateral_range: 60            # 3 km either side of the start-goal line
mission:
  takeoff: {heading_deg: 100}  # KHIE runway 10 (true heading about 100 deg)
simulation:
  aircraft: c172p              # the figures of docs and README were flown on it (auto would pick the sprinter)
