# yaml-language-server: $schema=scenario.schema.json
name: paper_obstacle
description: |
  Section V, Obstacles, and Section VII, Obstacle avoidance. The paper's
  16-node example (cars 2-4, 6-8, 10-12, 14-16 at x = 30, 60, 90 m; b = 0.4,
  k = 0.001, g_y = 50, g_x = 30) meets a stationary obstacle: at t = 100 s a
  circle of radius 1.5 m appears at x = 92 m, 20 m behind level 2 and 30 m
  ahead of level 3, so (as in the paper) it affects the cars from 10 onwards
  only. It is a node of both graphs with zero velocity; each car that senses
  it counts it as one more in-neighbour (sensing.obstacle_weight: equal).
  The leader is slow (v0 = 0.2 m/s) and the lateral gain 4x the paper's
  (k_x = 0.004): with the paper's k_x = 0.001 and v0 = 1 the cars pass it
  only ~2 m further away than they came.
  The paper claims: car 12 goes around the obstacle, car 11 moves towards it
  (to keep g_x from both car 12 and the obstacle), and the y-velocities of
  "cars 11 to 13" drop while they sense it and recover after. The model
  gives: car 12 moves left to x = 77.5 m (12.5 m aside) and back to 90 m;
  car 11 moves right, towards the obstacle, by 0.9 m (it keeps g_x from car
  10 and from the obstacle; it does not see car 12, which is on its right);
  the same happens one level down (car 16 to 77.0 m, car 15 +0.9 m). In y,
  the cars that have it in their cone -- 11, 12, 14, 15 and 16 (car 10 never
  does: it is 62 m to the side; 13 is a boundary node in the paper's
  numbering) -- slow from 0.2 to ~0.14 m/s and recover. Levels 1 and 2 do
  not move. No car touches it. In the viewer: the obstacle (O0) appears at
  t = 100 s (event log), Y and X arrows from it to the cars that sense it,
  those cars swerve and slow, the switch log lists the obstacle edges as they
  appear and disappear, and the errors decay after level 4 has passed. The
  obstacle is removed at t = 2500 s.
seed: 11
time: {dt_s: 0.1, substeps: 1, duration_s: 3000, record_every: 50}
road: {width_m: 120, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 0.2}
sensing:
  y: {cone_deg: 120, range_m: 90}
  # 45 m (as paper_steady): a car sees its left neighbour 30 m away (or the
  # wall) and not the level ahead, so an obstacle it senses gets W/2 in X.
  x: {cone_deg: 180, range_m: 45}
  level_tol_m: 12.0
  # Each obstacle a car senses counts as one more in-neighbour (W/(d+1)).
  obstacle_weight: equal
laws:
  W: 1.0
  y: {b: 0.4, k: 0.001, g_m: 50}
  # k_x = 0.004 (4x the paper's): with 0.001 car 12 moves only ~6 m aside.
  x: {b: 0.4, k: 0.004, g_m: 30}
  split: equal
  c_policy: recompute
formation:
  levels: 4
  per_level: 3
  x_f: [1, 2, 3]
  jitter_m: 0.0
  jitter_mps: 0.0
expect:
  collisions: 0
  max_lateral_error_m: 0.3
  max_level_gap_error_m: 0.5
  quick: {duration_s: 300, collisions: 0, min_gap_m: 5}
events:
  # At t = 100 s level 2 is at y = 124.5 m and level 3 at 74.5 m (v0 = 0.2):
  # the obstacle appears 20 m behind level 2 (which looks forward and never
  # sees it) and 30 m ahead of level 3, 2 m to the right of car 12's line.
  - {at_s: 100, action: add_obstacle, name: rock, x_m: 92, y_m: 104.5, shape: circle, radius_m: 1.5}
  - {at_s: 2500, action: remove_obstacle, name: rock}
