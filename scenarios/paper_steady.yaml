# yaml-language-server: $schema=scenario.schema.json
name: paper_steady
description: |
  The paper's Section VII example: 4 levels of 3 cars beside the left road
  boundary (boundary nodes 1, 5, 9, 13; cars 2-4, 6-8, 10-12, 14-16),
  b = 0.4, k = 0.001, g_y = 50, g_x = 30, cones of 120 and 180 degrees,
  started off equilibrium. Theorem 3.1 predicts a gap of g_y/W = 50 m between
  consecutive levels (and between the leader and level 1), all cars of a level
  at the same y, and every car at the leader's speed; Theorem 4.1 with
  C = L x_f predicts x = g_x x_f = 30, 60, 90 m from the left wall. The slow
  mode of the paper's gains is about -k/b = -0.0025 1/s, so settling takes
  a couple of thousand seconds. In the viewer: the boxes drift into a
  4x3 grid while the spacing errors in the time series decay to zero.
seed: 7
time: {dt_s: 0.1, substeps: 1, duration_s: 5000, record_every: 50}
road: {width_m: 120, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 1.0}
sensing:
  # The Y range sees the whole level ahead (farthest at sqrt(60^2+50^2) = 78 m)
  # and never two levels ahead (100 m); the X range sees the neighbour 30 m
  # to the left (or the wall) and not the level ahead (50 m).
  y: {cone_deg: 120, range_m: 90}
  x: {cone_deg: 180, range_m: 45}
  # Cars of one level start up to 10 m apart in y (jitter 5 m): within this
  # tolerance they count as level, and lateral influence runs outwards from
  # the wall, so every car keeps a path to its boundary node (B4).
  level_tol_m: 12.0
laws:
  W: 1.0
  y: {b: 0.4, k: 0.001, g_m: 50}
  x: {b: 0.4, k: 0.001, g_m: 30}
  split: equal
formation:
  levels: 4
  per_level: 3
  x_f: [1, 2, 3]
  jitter_m: 5.0
  jitter_mps: 0.2
expect:
  # Theorems 3.1 and 4.1 at t = 5000 s (measured ~1e-5), with room to spare.
  collisions: 0
  cars_off_road: 0
  min_gap_m: 20
  min_wall_gap_m: 20
  max_level_gap_error_m: 0.01
  max_lateral_error_m: 0.01
  max_speed_error_mps: 0.001
  quick:
    # The first 300 s: the transient, where cars come closest.
    duration_s: 300
    collisions: 0
    cars_off_road: 0
    min_gap_m: 20
    min_wall_gap_m: 20
