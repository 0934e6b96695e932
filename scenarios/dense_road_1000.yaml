# yaml-language-server: $schema=scenario.schema.json
name: dense_road_1000
description: |
  1,000 cars (40 levels of 25) on a 104 m wide road, the paper's laws with
  gains scaled for real-time viewing (b = 1.2, k = 0.36: each car's own pole
  pair is critically damped, time constant about 1.7 s). Levels are 10 m
  apart (g_y / W), cars 4 m apart inside a level (g_x), so every car sees a
  handful of others: about five cars of the level ahead in its 120-degree Y
  cone within 15 m, and its left neighbour (or the wall) in X within 6 m.
  Started with 0.3 m of position jitter. Theorem 3.1 predicts 10 m level
  gaps and equal y within a level; Theorem 4.1 x = 4 x_f m from the left
  wall. In the viewer: a dense grid of boxes whose spacing errors decay in
  a few tens of seconds while the formation drives at 10 m/s. This is the
  scale scenario of the performance issue: the tests run it briefly.
seed: 3
time: {dt_s: 0.05, substeps: 1, duration_s: 60, record_every: 20}
road: {width_m: 104, boundary: left}
car: {length_m: 3.0, width_m: 1.5, mass_kg: 1000}
leader: {speed_mps: 10.0}
sensing:
  y: {cone_deg: 120, range_m: 15}
  x: {cone_deg: 180, range_m: 6}
  level_tol_m: 1.0
laws:
  W: 1.0
  y: {b: 1.2, k: 0.36, g_m: 10}
  x: {b: 1.2, k: 0.36, g_m: 4}
formation: {levels: 40, per_level: 25, jitter_m: 0.3, jitter_mps: 0.05}
expect:
  # Guarded by the expect: block: 1,000 cars 10 m x 4 m apart never touch (closest ~1.9 m body to body).
  collisions: 0
  cars_off_road: 0
  min_gap_m: 1.0
  min_wall_gap_m: 1.0
  quick: {duration_s: 10, collisions: 0, cars_off_road: 0, min_gap_m: 1.0, min_wall_gap_m: 1.0}
