# yaml-language-server: $schema=scenario.schema.json
name: multi_level_influence
description: |
  Influence over two levels (the paper's closing remark of Section IV says the
  one-level assumption A5 "can be easily extended"). Every car of levels 2-4
  sees both cars of the level ahead and both cars two levels ahead (level 2:
  the leader as its second-level node); weights are normalised so every
  in-weight is W = 1 (A7 holds). The graph is still acyclic and stable, but
  the spacing is no longer g_y/W = 50 m per level: a car now balances its
  gaps to two levels, and L~ d = g_y puts the levels 50, 83.3, 116.7, 150 m
  behind the leader, i.e. gaps [50, 33.3, 33.3, 33.3] m (level 2 weighs the
  leader as a second-level node). Levels are the longest path from the
  leader (hops would merge levels across the two-level edges). `laneless
  analyze` flags one_level, naming the two-level edges, and prints these
  gaps; the run settles on them (the ghost boxes show where).
seed: 5
time: {dt_s: 0.1, substeps: 1, duration_s: 800, record_every: 10}
road: {width_m: 90, boundary: left}
leader: {speed_mps: 1.0}
sensing:
  y: {cone_deg: 120, range_m: 90}
  x: {cone_deg: 180, range_m: 45}
  level_tol_m: 6.0
laws:
  W: 1.0
  y: {b: 0.4, k: 0.01, g_m: 50}
  x: {b: 0.4, k: 0.01, g_m: 30}
formation:
  levels: 4
  per_level: 2
  x_f: [1, 2]
  jitter_m: 1.5
  jitter_mps: 0.1
graphs:
  y:
    normalize: true
    edges:
      - [0, 2]
      - [0, 3]
      # level 2: both level-1 cars and (two levels up) the leader
      - [2, 5]
      - [3, 5]
      - [0, 5]
      - [2, 6]
      - [3, 6]
      - [0, 6]
      # level 3: level 2 and level 1
      - [5, 8]
      - [6, 8]
      - [2, 8]
      - [3, 8]
      - [5, 9]
      - [6, 9]
      - [2, 9]
      - [3, 9]
      # level 4: level 3 and level 2
      - [8, 11]
      - [9, 11]
      - [5, 11]
      - [6, 11]
      - [8, 12]
      - [9, 12]
      - [5, 12]
      - [6, 12]
expect:
  # Guarded by the expect: block: unequal spacing, but no car comes near another or a wall.
  collisions: 0
  cars_off_road: 0
  min_gap_m: 10
  min_wall_gap_m: 10
