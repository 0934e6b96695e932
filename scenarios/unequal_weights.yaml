# yaml-language-server: $schema=scenario.schema.json
name: unequal_weights
description: |
  An unweighted Y graph (every edge weight 1, not normalised) drawn by hand:
  the front level's cars see only the leader (in-weight 1), every car of
  levels 2 and 3 sees both cars of the level ahead (in-weight 2). The paper's
  Lemma allows this (lower-triangular L, the same diagonal below level one),
  but Theorems 3.1/5.1 assume equal in-weight W, and the spacing is not
  g_y/W = 50 m: the equilibrium of eq. (2), L~ d = g_y, puts level 1 at
  g_y/1 = 50 m behind the leader and every further level g_y/2 = 25 m behind
  the one ahead. `laneless analyze` reports equal_in_weight failing (cars
  5, 6, 8, 9 at 2) and the solved gaps [50, 25, 25]; the run settles there.
  In the viewer: levels 2 and 3 close up to half the first gap, onto their
  ghost boxes.
seed: 3
time: {dt_s: 0.1, substeps: 1, duration_s: 600, record_every: 10}
road: {width_m: 90, boundary: left}
leader: {speed_mps: 1.0}
sensing:
  y: {cone_deg: 120, range_m: 90}
  x: {cone_deg: 180, range_m: 45}
  level_tol_m: 8.0
laws:
  W: 1.0
  y: {b: 0.4, k: 0.01, g_m: 50}
  x: {b: 0.4, k: 0.01, g_m: 30}
formation:
  levels: 3
  per_level: 2
  x_f: [1, 2]
  jitter_m: 2.0
  jitter_mps: 0.1
graphs:
  y:
    normalize: false
    edges:
      - [0, 2, 1]
      - [0, 3, 1]
      - [2, 5, 1]
      - [3, 5, 1]
      - [2, 6, 1]
      - [3, 6, 1]
      - [5, 8, 1]
      - [6, 8, 1]
      - [5, 9, 1]
      - [6, 9, 1]
expect:
  # Guarded by the expect: block: unequal level gaps, but no car comes near another or a wall.
  collisions: 0
  cars_off_road: 0
  min_gap_m: 10
  min_wall_gap_m: 10
