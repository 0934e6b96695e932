name: consensus_vs_idm
description: |
  The paper's consensus law (eq. (2)) against the Intelligent Driver Model
  (Treiber, Hennecke and Helbing 2000, its Table 1 parameters) on the
  longitudinal axis of the dense convoy scenarios/quick_convoy.yaml (3 x 3
  cars, 20 m apart at 10 m/s, started off equilibrium); the lateral law
  stays the paper's eq. (4). Four variants: each law with the leader at
  the cars' 10 m/s and at 14 m/s. Measured per law: the level
  gap error at the end against the paper's g_y/W = 20 m (IDM settles on
  its own equilibrium spacing s_e + car length = 22.6 m, so it ends
  2.57 m off; its error against that is law.spacing_error_m in the run
  summary), the speed error, contacts and the closest body gap. `laneless analyze
  quick_convoy --set laws.y.model=idm` says beforehand that IDM with these
  parameters is string unstable at 10 m/s (f_v^2 - 2 f_dv f_v - 2 f_s < 0):
  a disturbance slower than 0.22 rad/s grows along a long convoy. For the
  paper's steady formation under both laws, and the figure, run
  `python examples/compare_laws.py paper_steady --duration 3000`.
scenario: quick_convoy.yaml
grid:
  laws.y.model: [consensus, idm]
  leader.speed_mps: [10, 14]   # the cars start at 10 m/s: at 14 the leader pulls away and both laws catch up
measure:
  - max_level_gap_error_m
  - max_speed_error_mps
  - collisions.car_car
  - min_gap_m
  - sim_time_s
results:
  dir: recordings/sweeps/consensus_vs_idm
  format: csv
  record: false
