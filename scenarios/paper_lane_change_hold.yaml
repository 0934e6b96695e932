# yaml-language-server: $schema=scenario.schema.json
name: paper_lane_change_hold
description: |
  paper_lane_change.yaml with the hold C policy on a 240 m road: each car
  keeps the z_i of C it computed at the start, and only car 6 recomputes its
  own when it rejoins (its x_f changed). This is the policy the paper's Lane
  change narrative implies. The model gives: while car 6 crosses, the
  velocity term of eq. (4) drags the cars that sense it to the right (as
  with recompute), but now nothing brings them back: at every graph switch
  the held z_i no longer equal (L x_f)_i, and the equilibrium of a held z on
  the graph a car sees where it is lies elsewhere. Cars 7 and 8 settle near
  x = 123 and 151.5 m (not 60 and 90 m), level 3 and 4 cars spread to the
  right (up to 183 and 215 m), and cars 10 and 14 are promoted one level
  (they take the level 2 and 3 places on the left that car 6 and the
  drifting cars left free, at x = 15 and 7.5 m). So the
  paper's "cars 7, 8 are moving closer to car 5" does not hold under hold
  either: they move away from it, following car 6. The road is 240 m wide
  so the drift is visible without wall contacts (on 150 m, cars 8, 12 and 16
  drift into the right wall). In the viewer: the boxes of levels 2-4 slide
  right after t = 100 s and stay there; the lateral error in the time
  series does not return to zero; the event log shows the switches.
seed: 5
time: {dt_s: 0.1, substeps: 1, duration_s: 4000, record_every: 50}
road: {width_m: 240, boundary: left}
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
  c_policy: hold
formation:
  levels: 4
  per_level: 3
  x_f: [1, 2, 3]
  jitter_m: 0.0
  jitter_mps: 0.0
expect:
  # The drift is the point: only contacts are bounded (the tests check the drift).
  collisions: 0
  quick: {duration_s: 300, collisions: 0, min_gap_m: 5}
events:
  - {at_s: 100, action: lane_change, car: 6, to: {x_m: 120, level: 1, x_f: 4}, duration_s: 400}
