# yaml-language-server: $schema=scenario.schema.json
name: cyclic_lateral_graph
description: |
  One level of four cars with a hand-drawn X graph the cone rule cannot make:
  a directed cycle 2 -> 3 -> 4 -> 5 -> 2, rooted at the wall through car 2
  (B1 -> 2 with weight 0.1, 5 -> 2 with 0.9; every in-weight is W = 1, so
  B4 and A7 hold). The reduced Laplacian has complex eigenvalues 1 +- 0.974i,
  and for mu = a + ib the law is stable only if
  b_x^2/k_x > Im(mu)^2 / (Re(mu) |mu|^2) = 0.487 (Ren-Atkins, derived by the
  Routh-Hurwitz test in sandbox/analysis.py). These gains give
  b_x^2/k_x = 0.2: `laneless analyze` says X is NOT stable (margin +0.041 1/s)
  and the run diverges laterally, the cars swinging ever wider until they hit
  each other and the walls (counted as contacts) or the speed guard stops
  the run. With --set laws.x.b=0.4 (b^2/k = 3.2) the same graph is stable.
seed: 11
time: {dt_s: 0.1, substeps: 1, duration_s: 400, record_every: 5}
road: {width_m: 150, boundary: left}
leader: {speed_mps: 1.0}
sensing:
  y: {cone_deg: 120, range_m: 90}
  x: {cone_deg: 180, range_m: 45}
  level_tol_m: 3.0
laws:
  W: 1.0
  y: {b: 0.4, k: 0.01, g_m: 50}
  x: {b: 0.1, k: 0.05, g_m: 30}
formation:
  levels: 1
  per_level: 4
  x_f: [1, 2, 3, 4]
  jitter_m: 0.5
  jitter_mps: 0.05
graphs:
  x:
    normalize: false
    edges:
      - [B1, 2, 0.1]
      - [5, 2, 0.9]
      - [2, 3, 1.0]
      - [3, 4, 1.0]
      - [4, 5, 1.0]
expect:
  # A must-collide scenario: the lateral divergence is only seen
  # through its contacts. The full run's counts (43 car-car, 14 car-wall,
  # cars 2 and 5 pushed 0.4-0.7 m into the walls) depend on every detail of a
  # divergent motion, so they are bounded below; the first 150 s are counted
  # exactly.
  collisions: {car_car: {min: 20}, car_wall: {min: 5}, car_obstacle: 0}
  cars_off_road: {min: 1}
  quick:
    duration_s: 150
    collisions: {car_car: 6, car_wall: 1, car_obstacle: 0}
    cars_off_road: 0
