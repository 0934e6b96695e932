# yaml-language-server: $schema=scenario.schema.json
name: road_narrowing
description: |
  Sections V and VI: the road narrows and widens again. The walls are
  polylines (road.left / road.right): from y = 1200 to 1400 m the road goes
  from 0..120 m to 10..90 m; from y = 4400 to 4600 m it widens back. The
  walls are real static bodies along those lines, and the boundary car of
  each level (B2) sits on the left wall line at that level's y, so a level's
  equilibrium x = x_wall + g_x x_f moves with the wall. Cars must come
  closer before the wall does: at t = 50 s every car changes g_x from 30 to
  20 m (an impulse effect of Section VI), so the formation goes from
  x = 30, 60, 90 m to 20, 40, 60 m before level 1 reaches the narrowing
  (t ~ 1045 s), then follows the left wall to 30, 50, 70 m inside it; after
  level 4 has left the wide end (t ~ 4596 s) g_x goes back to 30 m at
  t = 4650 s. The model gives the paper's picture: no car comes within 11 m
  of a wall, every level tracks its wall line with the slow lateral mode
  (time constant b/k = 400 s), no contact. In the viewer: the wall lines
  bend in and out, the boxes close up, shift with the left wall in the
  narrow section, and spread again; the lateral error shows each transient.
seed: 19
time: {dt_s: 0.1, substeps: 1, duration_s: 8000, record_every: 50}
road:
  width_m: 120
  boundary: left
  # Wall lines as [y_m, x_m] points: from y = 1200 to 1400 m the road goes
  # from 0..120 m to 10..90 m, and widens back from y = 4400 to 4600 m.
  left: [[1200, 0], [1400, 10], [4400, 10], [4600, 0]]
  right: [[1200, 120], [1400, 90], [4400, 90], [4600, 120]]
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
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
  jitter_m: 0.0
  jitter_mps: 0.0
expect:
  collisions: 0
  min_wall_gap_m: 10
  max_lateral_error_m: 0.3
  max_level_gap_error_m: 0.5
  quick: {duration_s: 300, collisions: 0, min_gap_m: 5}
events:
  # Level 1 reaches y = 1200 m at t ~ 1045 s; level 4 leaves y = 4600 m at t ~ 4596 s.
  - {at_s: 50, action: set_g_x, g_m: 20}
  - {at_s: 4650, action: set_g_x, g_m: 30}
