name: quick_convoy
description: |
  A small, fast convoy for watching the laws act in real time: 3 levels of 3
  cars behind a leader at 10 m/s on a 16 m road with its boundary on the left
  (boundary nodes 1, 5, 9; cars 2-4, 6-8, 10-12). The gains are scaled up
  from the paper's (b = 1.2, k = 0.36: a critically damped pair at -0.6 1/s,
  time constant under 2 s), so the formation settles within about 30 s of
  sim time instead of thousands. Theorem 3.1 predicts levels g_y/W = 20 m
  apart (and 20 m behind the leader), the cars of a level at one y and every
  car at 10 m/s; Theorem 4.1 with C = L x_f predicts x = g_x x_f = 4, 8, 12 m
  from the left wall. In the viewer: the jittered boxes straighten into a
  3x3 grid within the first 10-20 s while the spacing errors in the time
  series fall by orders of magnitude, with no contact events.
seed: 3
time: {dt_s: 0.05, substeps: 1, duration_s: 60, record_every: 1}
road: {width_m: 16, boundary: left}
car: {length_m: 4.5, width_m: 1.8, mass_kg: 1200}
leader: {speed_mps: 10.0}
sensing:
  # Y: the whole level ahead (farthest at sqrt(8^2 + 20^2) = 21.5 m, plus
  # jitter) is in range, two levels ahead (40 m) never is. A car of the same
  # level is at least 3 m to the side and within 1 m in y, i.e. more than
  # 60 degrees off the axis: outside the 120 degree Y cone.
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
formation:
  levels: 3
  per_level: 3
  x_f: [1, 2, 3]
  jitter_m: 0.5
  jitter_mps: 0.5
