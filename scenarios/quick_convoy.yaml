# yaml-language-server: $schema=scenario.schema.json
name: quick_convoy
description: |
  A small, fast convoy for watching the laws act in real time: 3 levels of 3
  cars behind a leader at 10 m/s on a 16 m road with its boundary on the left
  (boundary nodes 1, 5, 9; cars 2-4, 6-8, 10-12). The gains are scaled up
  from the paper's (b = 1.2, k = 0.36: a critically damped pair at -0.6 1/s,
  time constant under 2 s), so the formation settles in about 15 s of sim
  time instead of thousands. It starts off equilibrium: level 2 is 3 m too
  close behind level 1 and level 3 is 3 m too far back, and the levels sit
  1-1.5 m to the left or right of their slots. Theorem 3.1 predicts levels
  g_y/W = 20 m apart (and 20 m behind the leader), the cars of a level at
  one y and every car at 10 m/s; Theorem 4.1 with C = L x_f predicts
  x = g_x x_f = 4, 8, 12 m from the left wall. In the viewer: level 2 drops
  back and level 3 closes up while each level slides sideways onto its
  slots, all within the first 10-15 s; the spacing errors in the time series
  fall by ten orders of magnitude over the minute; no contact events and no
  graph switches.
seed: 3
time: {dt_s: 0.05, substeps: 1, duration_s: 60, record_every: 1}
road: {width_m: 16, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 10.0}
sensing:
  # Y: the whole level ahead (farthest at sqrt(8^2 + 20^2) = 21.5 m; with
  # the start's offsets: at most 28 m) is in range, two levels ahead (40 m)
  # is not. Cars of one level share y and speed, so they never enter each
  # other's Y cone.
  y: {cone_deg: 120, range_m: 30}
  # X: the neighbour 4 m to the left (or the wall) is in range, the level
  # ahead (20 m) is not.
  x: {cone_deg: 180, range_m: 6}
  level_tol_m: 3.0
laws:
  W: 1.0
  y: {b: 1.2, k: 0.36, g_m: 20}
  x: {b: 1.2, k: 0.36, g_m: 4}
  split: equal
# Off equilibrium, so the settling is easy to see (slots: y = 44.5, 24.5, 4.5;
# x = 4, 8, 12): level 1 is 1.5 m left of its slots, level 2 is 3 m too close
# behind it and 1.5 m right, level 3 is 3 m too far back and 1 m left. Cars
# of a level share y and speed, so they stay level while they settle.
cars:
  - {id: 2, x_m: 2.5, y_m: 44.5, vx_mps: 0, vy_mps: 10, x_f: 1}
  - {id: 3, x_m: 6.5, y_m: 44.5, vx_mps: 0, vy_mps: 10, x_f: 2}
  - {id: 4, x_m: 10.5, y_m: 44.5, vx_mps: 0, vy_mps: 10, x_f: 3}
  - {id: 6, x_m: 5.5, y_m: 27.5, vx_mps: 0, vy_mps: 10, x_f: 1}
  - {id: 7, x_m: 9.5, y_m: 27.5, vx_mps: 0, vy_mps: 10, x_f: 2}
  - {id: 8, x_m: 13.5, y_m: 27.5, vx_mps: 0, vy_mps: 10, x_f: 3}
  - {id: 10, x_m: 3.0, y_m: 1.5, vx_mps: 0, vy_mps: 10, x_f: 1}
  - {id: 11, x_m: 7.0, y_m: 1.5, vx_mps: 0, vy_mps: 10, x_f: 2}
  - {id: 12, x_m: 11.0, y_m: 1.5, vx_mps: 0, vy_mps: 10, x_f: 3}
expect:
  # Guarded by the expect: block: the off-equilibrium start settles without a contact (closest ~2 m).
  collisions: 0
  cars_off_road: 0
  min_gap_m: 1.0
  min_wall_gap_m: 0.8
