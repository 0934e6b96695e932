# yaml-language-server: $schema=scenario.schema.json
name: impulse_counterexample
description: |
  Theorem 6.1 says an impulse is harmless when ||y~(t+)|| <= ||y~(t)||. This
  2-car chain (leader -> car 1 -> car 2) gets a periodic impulse that breaks
  that claim: every second each car's g_y is reset, from the current state,
  so that the Y position error (y - y*, the two cars as one pair) is rotated
  by 94.5 degrees. ||y~|| is exactly the same after every jump (the paper's
  condition holds at every one of the 4,000 jumps), yet the error grows like
  exp(0.0008 t): the monodromy of "flow 1 s, rotate" has spectral radius
  1.0008 with these gains (1.00008 with the paper's k = 0.001, where 94.5
  degrees is the worst angle). The corrected condition V_P(z(t+)) <= V_P(z(t)),
  with P the switching certificate, fails at many jumps, and the monitor logs
  each. In the viewer: the ghost boxes (the moving equilibrium) jump every
  second, the level-gap error in the time series grows instead of decaying,
  and the events log the impulses that raise V_P.
seed: 1
time: {dt_s: 0.1, substeps: 1, duration_s: 4000, record_every: 10}
road: {width_m: 40, boundary: left}
leader: {speed_mps: 1.0, y_m: 150}
sensing:
  y: {cone_deg: 120, range_m: 90}
  x: {cone_deg: 180, range_m: 45}
laws:
  W: 1.0
  y: {b: 0.4, k: 0.01, g_m: 50}
  x: {b: 0.4, k: 0.01, g_m: 20}
cars:
  - {id: 1, x_m: 20, y_m: 100.3, vy_mps: 1.0, x_f: 1}
  - {id: 2, x_m: 20, y_m: 49.8, vy_mps: 1.0, x_f: 1}
impulses:
  rotate_y: {angle_deg: 94.5, every_s: 1.0}
expect:
  # Guarded by the expect: block: the growth is in the spacing errors, never a contact.
  collisions: 0
  cars_off_road: 0
  min_gap_m: 20
  min_wall_gap_m: 10
  quick: {duration_s: 400, collisions: 0, cars_off_road: 0, min_gap_m: 20, min_wall_gap_m: 10}
