# yaml-language-server: $schema=scenario.schema.json
name: paper_obstacle_levels
description: |
  Section VII, Obstacle avoidance, set up as the paper describes it, to show
  how levels are counted (sensing.level_rule). The paper's 16-node example
  (cars 2-4, 6-8, 10-12, 14-16 at x = 30, 60, 90 m; b = 0.4, k = 0.001 on
  both axes, g_y = 50, g_x = 30), the leader at 0.2 m/s, started at
  equilibrium. At t = 100 s a small obstacle (radius 1 m) appears in the
  middle lane (x = 60 m) 20 m behind level 2 and stays. 20 m is more than
  level_tol (12 m), so level 2 never senses it, not even in X: as in the
  paper it affects the cars from 10 onwards only (the place paper_obstacle
  uses). Cars that sense it put half of W on it (obstacle_weight: 0.5).
  Why a car falls behind: the obstacle is a node at zero speed, so a car
  with it in its Y cone and half of W on it runs at about half its row's
  speed (0.2 -> 0.08-0.1 m/s) for as long as it sees it. The middle cars,
  which have it straight ahead, see it until they pass it: car 11 (from
  30 m) passes at t ~ 420 s, 86 m behind the nearest car of level 2; car
  15 (from 80 m) at t ~ 780 s, 94.5 m behind the nearest car of level 3.
  Cars 10, 12, 14 and 16 see it 30 m aside and lose it sooner.
  Y range 97 m (paper_steady has 90 m): with 90 m, car 15 loses sight of
  level 3 at t ~ 730 s and becomes a level of its own under either rule
  (5 levels at the end). 97 m stays in paper_steady's window: it sees the
  whole level ahead (farthest at sqrt(60^2+50^2) = 78 m) and never two
  levels ahead (100 m, the closest any car comes to a car two rows ahead
  in this run); margins 2.5 m (94.5 m needed) and 3 m. Same trajectories
  for any range in 95-99 m.
  With level_rule: hops (this file, the paper's A4) every car keeps its
  formation level at every tick: a car that falls behind a level-mate still
  sees the row ahead. No "levels:" event; the level-gap error peaks at
  38.7 m (t ~ 670 s), is back under 0.5 m from t ~ 2475 s and 0.13 m at the
  end (Corollary of Section V, Theorem 5.1); no contacts.
  With --set sensing.level_rule=longest, car 11 falls behind car 12 and
  into its Y cone and is re-levelled (event "levels: 4 -> 5" at 342.6 s,
  cars 14-16 follow to level 5), then car 15, slowed in turn, falls behind
  14 and 16 ("levels: 5 -> 6" at 902.0 s). The run ends with 6 levels (car
  11 in level 4, 15 in 6, 16 in 5): a valid equilibrium of the final graph,
  not the recovery of the Corollary; car 11, now beside car 14 in level 4,
  is pushed to the right wall (touches it at 1664 s; lateral error 57 m).
  Under both rules the left level-mate of cars 12 (321-373 s) and 16
  (710-750 s) falls more than level_tol behind them, so for those windows
  they sense only the obstacle in X (WARN events: the Corollary's premise
  fails in X there).
  In the viewer: the obstacle O0 from t = 100 s, cars 11 and 15 swerving
  and slowing, the level colours of the boxes, and under longest the event
  log's "levels: 4 -> 5" / "5 -> 6" lines.
seed: 11
time: {dt_s: 0.1, substeps: 1, duration_s: 3000, record_every: 50}
road: {width_m: 120, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 0.2}
sensing:
  # 97 m: see the description (the middle cars pass the obstacle up to
  # 94.5 m behind the row ahead; two rows ahead are never nearer than 100 m).
  y: {cone_deg: 120, range_m: 97}
  # As paper_steady: the left neighbour 30 m away (or the wall), not the level ahead.
  x: {cone_deg: 180, range_m: 45}
  level_tol_m: 12.0
  obstacle_weight: 0.5
  level_rule: hops
laws:
  W: 1.0
  y: {b: 0.4, k: 0.001, g_m: 50}
  x: {b: 0.4, k: 0.001, g_m: 30}
  split: equal
  c_policy: recompute
formation:
  levels: 4
  per_level: 3
  x_f: [1, 2, 3]
  jitter_m: 0.0
  jitter_mps: 0.0
expect:
  # At t = 3000 s under hops, about twice what was measured (level gap 0.134 m,
  # lateral 0.035 m, speed 0.00055 m/s, same-level spread 0.086 m) and half
  # the closest approaches (cars 25.1 m, wall 24.3 m).
  collisions: 0
  cars_off_road: 0
  min_gap_m: 12
  min_wall_gap_m: 12
  max_level_gap_error_m: 0.3
  max_lateral_error_m: 0.07
  max_speed_error_mps: 0.001
  max_same_level_spread_m: 0.17
  quick:
    # The first 900 s: both middle cars pass the obstacle (t ~ 420 and 780 s).
    duration_s: 900
    collisions: 0
    cars_off_road: 0
    min_gap_m: 12
    min_wall_gap_m: 12
events:
  # At t = 100 s level 2 is at y = 124.5 m and level 3 at 74.5 m (v0 = 0.2):
  # the obstacle appears 20 m behind level 2 and 30 m ahead of level 3, on
  # the line of cars 11 and 15.
  - {at_s: 100, action: add_obstacle, name: rock, x_m: 60, y_m: 104.5, shape: circle, radius_m: 1.0}
