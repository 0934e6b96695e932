# yaml-language-server: $schema=scenario.schema.json
name: rogue_driver
description: |
  Section VI, Stability under impulse effects: a "rogue driver". The
  paper's 16-node example at equilibrium; at t = 100 s car 11 (level 3,
  middle) alone changes its own constants: g_y from 50 to 60 m and x_f from
  2 to 2.3 (x from 60 to 69 m). A single impulse into a stable system. The
  paper's Theorem 6.1 guarantees exponential stability if the jump satisfies
  ||y~(t+)|| <= ||y~(t)||; starting from equilibrium it cannot (the event log
  prints both norms: 0 before, 13.5 m after: 10 m in y and 9 m in x), and
  the system converges anyway (the condition is sufficient, not necessary,
  and the paper's own formation change breaks it too). The model gives the
  new equilibrium of the same graphs: car 11 settles g_y,11 / W = 60 m
  behind level 2 (10 m behind cars 10 and 12) at x = 69 m; every level-4 car
  puts W/3 on car 11, so level 4 falls back 10/3 = 3.3 m; nobody else moves
  laterally. The change is kept small on purpose: a car that falls back
  more than ~17 m sees its own level-mates ahead in its cone, drops one level
  along the longest chain (A4/A5) and then follows them alone; the levels
  behind it cascade down with it (try g_m: 70). The paper's level-gap
  metric (one g_y for all) reads the rogue's own choice as an error of
  ~2.5 m with a same-level spread of 10 m; the per-car error against each
  car's own g_y (the events section of the summary) goes to zero. In the
  viewer: car 11 drops back and slides right, level 4 eases back, and the
  errors in the time series jump at t = 100 s and decay.
seed: 13
time: {dt_s: 0.1, substeps: 1, duration_s: 3000, record_every: 50}
road: {width_m: 120, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 1.0}
sensing:
  y: {cone_deg: 120, range_m: 90}
  x: {cone_deg: 180, range_m: 65}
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
  # The paper's level-gap metric assumes one g_y for all: car 11's own 70 m reads as 5 m.
  collisions: 0
  max_lateral_error_m: 0.3
  quick: {duration_s: 300, collisions: 0, min_gap_m: 5}
events:
  - {at_s: 100, action: set_g_y, cars: [11], g_m: 60}
  - {at_s: 100, action: set_x_f, cars: [11], x_f: [2.3]}
