name: paper_gains
description: |
  The paper's Section VII formation (scenarios/paper_steady.yaml) over a
  7 x 7 grid of the longitudinal gains b and k, log-spaced around the
  paper's b = 0.4, k = 0.001 (a factor 8 either way, in steps of 2), each
  run for 1000 s instead of 5000 s, so the sweep takes about two minutes on
  2 cores. Theorem 3.1 says every b, k > 0 is stable for this graph (all
  eigenvalues mu of the reduced Laplacian equal W), so the predicted
  stability boundary lies outside the map; what the gains change is how
  fast the formation settles: the slowest root of
  lambda^2 + b W lambda + k W, about -k/b for the paper's gains. The map of
  max_level_gap_error_m after 1000 s (`laneless sweep-plot`) shows it, with
  the curve where the predicted settling time equals the run's length.
  For a map with a real stability boundary see cyclic_lateral_gains.sweep.yaml.
scenario: paper_steady.yaml
set:
  time.duration_s: 1000
  time.record_every: 100
grid:
  laws.y.b: {log: [0.05, 3.2], num: 7}       # 0.05, 0.1, ..., 3.2 (x2 steps)
  laws.y.k: {log: [0.000125, 0.008], num: 7}  # 1.25e-4 ... 8e-3 (x2 steps)
measure:
  - max_level_gap_error_m
  - max_lateral_error_m
  - max_speed_error_mps
  - max_same_level_spread_m
  - collisions.car_car
  - min_gap_m
  - sim_time_s
results:
  dir: recordings/sweeps/paper_gains
  format: csv
  record: false
