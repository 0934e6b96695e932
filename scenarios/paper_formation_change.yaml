# yaml-language-server: $schema=scenario.schema.json
name: paper_formation_change
description: |
  Section VII, Changing formations. The paper's 16-node example (boundary
  nodes 1, 5, 9, 13; cars 2-4, 6-8, 10-12, 14-16; b = 0.4, k = 0.001,
  g_y = 50, g_x = 30) starts at the equilibrium of its t = 2000 snapshot,
  x_f = [0 1 2 3 | 0 1 2 3 | 0 0.5 1 1.5 | 0 1 2 3] (level 3 at half spacing),
  and at t = 100 s switches to the t = 5000 snapshot,
  x_f = [0 1 2 3 | 0 0.5 1 1.5 | 0 1 2 3 | 0 0.5 1 1.5].
  The paper claims (Remark on x_f, Section VI) that changing x_f is an
  impulse effect after which the formation settles at x = g_x x_f: levels 2
  and 4 close up to 15 m spacing (x = 15, 30, 45 m), level 3 opens to 30 m
  (x = 30, 60, 90 m), level 1 does not move, and the level gap stays
  g_y/W = 50 m throughout. The model agrees: with C = L x_f recomputed on
  every graph (the default C policy) the lateral error decays with the slow
  mode -k/b (time constant ~400 s), settling within 1 % of g_x about
  2000 s after the change, with no contact. The change breaks
  Theorem 6.1's condition ||e(t+)|| <= ||e(t-)|| (the formation was at
  equilibrium, so e(t-) = 0) and still converges: that condition is
  sufficient, not necessary. In the viewer: at t = 100 s the event log shows
  set_x_f; the boxes of levels 2 and 4 drift towards the left wall and those
  of level 3 away from it, the X graph arrows (red) switch as cars enter and
  leave each other's range (each switch is logged with its edges), and the
  lateral error in the time series jumps to 45 m and decays to zero.
seed: 3
time: {dt_s: 0.1, substeps: 1, duration_s: 3000, record_every: 50}
road: {width_m: 120, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 1.0}
sensing:
  y: {cone_deg: 120, range_m: 90}
  # 65 m: a car sees the wall up to 65 m away, its level-mates up to 65 m to
  # its left and the level ahead (50 m) within +-41 m laterally.
  x: {cone_deg: 180, range_m: 65}
  level_tol_m: 12.0
laws:
  W: 1.0
  y: {b: 0.4, k: 0.001, g_m: 50}
  x: {b: 0.4, k: 0.001, g_m: 30}
  split: equal
  c_policy: recompute
formation:
  levels: 4
  per_level: 3
  x_f: [[1, 2, 3], [1, 2, 3], [0.5, 1, 1.5], [1, 2, 3]]
  jitter_m: 0.0
  jitter_mps: 0.0
expect:
  collisions: 0
  max_lateral_error_m: 0.3
  max_level_gap_error_m: 0.5
  quick: {duration_s: 300, collisions: 0, min_gap_m: 5}
events:
  - {at_s: 100, action: set_x_f, level: 2, x_f: [0.5, 1, 1.5]}
  - {at_s: 100, action: set_x_f, level: 3, x_f: [1, 2, 3]}
  - {at_s: 100, action: set_x_f, level: 4, x_f: [0.5, 1, 1.5]}
