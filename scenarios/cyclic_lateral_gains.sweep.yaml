name: cyclic_lateral_gains
description: |
  The hand-drawn cyclic X graph of scenarios/cyclic_lateral_graph.yaml (a
  directed cycle 2 -> 3 -> 4 -> 5 -> 2 rooted at the wall through car 2)
  over a 6 x 6 grid of the lateral gains b_x and k_x. Its reduced Laplacian
  has complex eigenvalues 1 +- 0.974i, so, unlike the paper's acyclic graphs,
  some gains b, k > 0 are unstable: Ren and Atkins' condition (derived
  exactly in sandbox/model/analysis/spectrum.py) needs b_x^2 / k_x > 0.487. The map of
  max_lateral_error_m shows the measured side of that boundary: runs above
  it settle, runs below it swing ever wider until the speed guard stops them
  (status fault) or the cars touch. The runs are cut to 200 s.
scenario: cyclic_lateral_graph.yaml
set:
  time.duration_s: 200
  time.record_every: 50
grid:
  laws.x.b: {log: [0.025, 0.8], num: 6}     # 0.025 ... 0.8 (x2 steps)
  laws.x.k: {log: [0.0125, 0.4], num: 6}    # 0.0125 ... 0.4 (x2 steps)
measure:
  - max_lateral_error_m
  - max_speed_error_mps
  - collisions.car_car
  - collisions.car_wall
  - sim_time_s
results:
  dir: recordings/sweeps/cyclic_lateral_gains
