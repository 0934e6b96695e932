# yaml-language-server: $schema=scenario.schema.json
name: mixed_traffic
description: |
  Mixed traffic on the paper's road: the Section VII example (4
  levels of 3 beside the left boundary, b = 0.4, k = 0.001, g_y = 50,
  g_x = 30, a 120 m road, cones of 120 and 180 degrees, the same start
  jitter as paper_steady) with the cars dealt a seeded mix of vehicle classes:
  40 % two-wheelers, 50 % cars, 10 % buses (12 cars: 5, 6 and 1), placed by a
  generator derived from the seed, so the jitter is the one the seed gives
  without a mix. Each body has its class's box and mass
  (sandbox/spec/vehicles.py); the laws command accelerations, so Theorems 3.1
  and 4.1 predict the same equilibrium as for identical cars: levels 50 m
  apart, x = 30, 60, 90 m. The paper's gains never ask for more than a few
  hundredths of a m/s^2, far below every class's limits: no car saturates, no
  contact. The summary's vehicles section gives each car's class and, per
  class, the spacing, lateral and speed errors at the end (all decaying with
  the slow mode, time constant ~400 s). In the viewer: boxes of three sizes
  drift into the 4x3 grid.
seed: 7
time: {dt_s: 0.1, substeps: 1, duration_s: 3000, record_every: 50}
road: {width_m: 120, boundary: left}
leader: {speed_mps: 1.0}
sensing:
  y: {cone_deg: 120, range_m: 90}
  x: {cone_deg: 180, range_m: 45}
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
  mix: {two_wheeler: 0.4, car: 0.5, bus: 0.1}
expect:
  collisions: 0
  cars_off_road: 0
  min_gap_m: 20
  min_wall_gap_m: 20
  # Measured at 3000 s: 0.002 m, 0.0026 m, 7e-6 m/s.
  max_level_gap_error_m: 0.01
  max_lateral_error_m: 0.01
  max_speed_error_mps: 0.001
  quick:
    duration_s: 300
    collisions: 0
    cars_off_road: 0
    min_gap_m: 20
    min_wall_gap_m: 20
