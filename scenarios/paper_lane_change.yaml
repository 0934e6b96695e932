# yaml-language-server: $schema=scenario.schema.json
name: paper_lane_change
description: |
  Section V, Lane Change, and Section VII, Lane change. The paper's 16-node
  example (cars 2-4, 6-8, 10-12, 14-16 at x = 30, 60, 90 m; g_y = 50,
  g_x = 30; b = 0.4, k = 0.001) on a 150 m road, at equilibrium. At
  t = 100 s car 6 (level 2, left) leaves the law and, as an external input,
  follows a smooth 400 s trajectory to the right of level 1 (x = 120 m, one
  level up); then it rejoins the laws with x_f = 4. Level 2's x_f is not
  changed. C policy: recompute (C = L x_f on every graph).
  The paper says cars 10 and 11 move closer to cars 5, 7, 8 in y while car 6
  passes, that level 2 keeps its spacing, and that cars 7 and 8 move closer
  to car 5 (level 2's boundary node). The model gives: (1) in y, while car 6
  climbs through the gap between levels 1 and 2 it is the only car of a
  level between them: the cars that see it ahead (7 and 8, from t ~ 230 to
  380 s) are one level below it along the longest chain, so A5 leaves them
  car 6 alone to follow; they are pulled forward by 19.5 and 16 m, and
  levels 3 and 4 with them (cars 10 and 11 by 21.5 m), then everyone
  settles back to 50 m gaps once car 6 has joined level 1: the paper's
  sentence holds; (2) in x, the others keep sensing car 6 as a neighbour,
  and the velocity term -b_x L^x v_x of eq. (4) drags the cars that see it
  to the right while it moves (car 7 to 108.7 m, car 8 to 133.1 m, car 12
  to 133.5 m); (3) with recompute they all return to x = g_x x_f (their x_f
  did not change, and C = L x_f gives x = g_x x_f on any graph with a
  spanning tree), so level 2 keeps its spacing, as the paper says, but the
  paper's "cars 7, 8 are moving closer to car 5" does not hold under
  recompute (nor under hold, see paper_lane_change_hold.yaml, where they
  drift away from it). Settled (1 % of g_x and g_y/W) ~2350 s after the
  lane change starts; no contact (car 8 passes 16 m from the right wall).
  In the viewer: the event log shows lane_change at t = 100 s, the graph
  switches (with their edges) while car 6 crosses and "lane_change done" at
  t = 500 s; the Y arrows re-route through car 6 and back; levels 2-4 surge
  forward and to the right and come back; the lateral and level gap errors
  rise and decay; car 6 ends beside car 4 at x = 120 m.
seed: 5
time: {dt_s: 0.1, substeps: 1, duration_s: 3000, record_every: 50}
road: {width_m: 150, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 1.0}
sensing:
  y: {cone_deg: 120, range_m: 90}
  # 65 m: car 7 (x = 60 m) still sees the wall once car 6 has left, so
  # level 2 keeps a spanning tree rooted at its boundary node (B4).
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
  x_f: [1, 2, 3]
  jitter_m: 0.0
  jitter_mps: 0.0
expect:
  collisions: 0
  max_lateral_error_m: 0.3
  max_level_gap_error_m: 0.5
  quick: {duration_s: 300, collisions: 0, min_gap_m: 5}
events:
  - {at_s: 100, action: lane_change, car: 6, to: {x_m: 120, level: 1, x_f: 4}, duration_s: 400}
